/*
 * assert_near(a, b, eps): |a - b| <= eps for doubles, failing the running CMocka test with
 * both values printed to 17 digits (cmocka's assert_float_equal casts its arguments to
 * float). Header-only, like tmpdir.h, because the bench programs do not link cmocka.
 */
#ifndef EIGCAL_TU_ASSERT_NEAR_H
#define EIGCAL_TU_ASSERT_NEAR_H

#include <math.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#define assert_near(a, b, eps) tu_near_check((double)(a), (double)(b), (eps), __FILE__, __LINE__)

static inline void tu_near_check(double a, double b, double eps, const char *file, int line)
{
    if (!(fabs(a - b) <= eps)) {
        print_error("%.17g != %.17g (tolerance %g)\n", a, b, eps);
        _fail(file, line);
    }
}

#endif
