/* Status codes: every code has its own message and unknown codes are named as such. This
 * suite includes only the umbrella header, so it also proves that eigcal/eigcal.h compiles
 * alone. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <setjmp.h>
#include <cmocka.h>

#include "eigcal/eigcal.h"

/* Each code from EIGCAL_OK down to EIGCAL_EFORMAT maps to a distinct, non-empty message. */
static void test_strerror_distinct_for_every_code(void **state)
{
    const char *msg[16];
    int n = 0;
    (void)state;
    for (int code = EIGCAL_OK; code >= EIGCAL_EFORMAT; code--) {
        const char *s = eigcal_strerror(code);
        assert_non_null(s);
        assert_true(strlen(s) > 0);
        assert_string_not_equal(s, "unknown eigcal status");
        for (int i = 0; i < n; i++) assert_string_not_equal(s, msg[i]);
        msg[n++] = s;
    }
    assert_int_equal(n, 1 - EIGCAL_EFORMAT);
    assert_string_equal(eigcal_strerror(EIGCAL_OK), "success");
}

/* Codes outside the enum (positive, one past the last, INT_MIN-like) are "unknown". */
static void test_strerror_unknown_codes(void **state)
{
    (void)state;
    assert_string_equal(eigcal_strerror(1), "unknown eigcal status");
    assert_string_equal(eigcal_strerror(EIGCAL_EFORMAT - 1), "unknown eigcal status");
    assert_string_equal(eigcal_strerror(-2147483647 - 1), "unknown eigcal status");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_strerror_distinct_for_every_code),
        cmocka_unit_test(test_strerror_unknown_codes),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
