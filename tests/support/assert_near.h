/*
 * assert_near(a, b, eps): |a - b| <= eps for doubles, failing the running CMocka test with
 * both values printed to 17 digits (cmocka's assert_float_equal casts its arguments to
 * float). assert_ok(rc, err): a host call returned 0, else the test fails with the message
 * the call left in err. Header-only, like tmpdir.h, because the bench programs do not link
 * cmocka.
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

#define assert_ok(rc, err) tu_ok_check((rc), (err), __FILE__, __LINE__)

static inline void tu_ok_check(int rc, const char *err, const char *file, int line)
{
    if (rc != 0) {
        print_error("returned %d: %s\n", rc, err);
        _fail(file, line);
    }
}

static inline void tu_near_check(double a, double b, double eps, const char *file, int line)
{
    if (!(fabs(a - b) <= eps)) {
        print_error("%.17g != %.17g (tolerance %g)\n", a, b, eps);
        _fail(file, line);
    }
}

#endif
