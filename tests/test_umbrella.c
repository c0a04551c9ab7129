/* The umbrella header compiles alone, and the static workspace macros work in a program
 * that includes nothing else. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "eigcal/eigcal.h"

/* A firmware-style static workspace sized by the macro matches the size query. */
static void test_static_workspace_sizes(void **state)
{
    static double work[EIGCAL_LM_WORK_DOUBLES(EIGCAL_MAX_PARAMS, 2000)];
    (void)state;
    assert_int_equal(sizeof work / sizeof work[0], eigcal_lm_work_doubles(EIGCAL_MAX_PARAMS, 2000));
    assert_true(eigcal_lm_work_doubles(8, 100) > eigcal_cost_work_doubles(8, 100));
    assert_string_equal(eigcal_strerror(EIGCAL_OK), "success");
    assert_string_equal(eigcal_strerror(12345), "unknown eigcal status");
    assert_int_equal(EIGCAL_MAX_PARAMS, EIGCAL_MAX_DEGREE + 3);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_static_workspace_sizes)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
