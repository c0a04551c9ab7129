/*
 * test_errors.c: the mapping of core status codes to host errno values (host/util/errors.h).
 */
#include "host/util/errors.h"

#include <errno.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

/* Every enum eigcal_status value, its host code; the codes a caller treats apart are
 * distinct, and every failure reads as a real errno through strerror. */
static void test_host_errno_table(void **state)
{
    static const struct {
        int status, host;
    } table[] = {{EIGCAL_OK, 0},
                 {EIGCAL_EINVAL, -EINVAL},
                 {EIGCAL_ENONFINITE, -EINVAL},
                 {EIGCAL_EDOMAIN, -EDOM},
                 {EIGCAL_ENOMEM, -ENOMEM},
                 {EIGCAL_ESINGULAR, -ERANGE},
                 {EIGCAL_ENOCONV, -ETIME},
                 {EIGCAL_EDATA, -ENODATA},
                 {EIGCAL_EFORMAT, -EINVAL}};
    const int distinct[] = {-EINVAL, -EDOM, -ENOMEM, -ERANGE, -ETIME, -ENODATA};
    size_t i, j;
    (void)state;
    /* the table covers the enum: -1 .. -8, no gaps */
    assert_int_equal(sizeof table / sizeof table[0], 1 - EIGCAL_EFORMAT);
    for (i = 0; i < sizeof table / sizeof table[0]; i++) {
        assert_int_equal(table[i].status, -(int)i);
        assert_int_equal(eigcal_host_errno(table[i].status), table[i].host);
        if (i > 0) {
            assert_true(table[i].host < 0);
            assert_null(strstr(strerror(-table[i].host), "Unknown"));
            assert_int_not_equal(table[i].host, -EPERM);
        }
    }
    for (i = 0; i < sizeof distinct / sizeof distinct[0]; i++)
        for (j = i + 1; j < sizeof distinct / sizeof distinct[0]; j++) assert_int_not_equal(distinct[i], distinct[j]);
    /* a non-negative count passes through; an unknown negative code is bad data */
    assert_int_equal(eigcal_host_errno(7), 7);
    assert_int_equal(eigcal_host_errno(-99), -EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_host_errno_table),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
