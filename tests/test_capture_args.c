/*
 * test_capture_args.c: eigcal-capture's command line (host/capture/capture_args.h).
 */
#include "host/capture/capture_args.h"

#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

static struct eigcal_capture_options o;
static struct eigcal_capture_args a;

/* Parse the NULL-ended args (argv[0] added). */
static int parse(const char **args)
{
    char *argv[40];
    int argc = 1;
    argv[0] = (char *)"eigcal-capture";
    while (args[argc - 1] != NULL)
        argv[argc] = (char *)args[argc - 1], argc++;
    eigcal_capture_options_default(&o);
    return eigcal_capture_args_parse(argc, argv, NULL, &o, &a);
}

/* Values land in the options and the devices; the old spellings still work. */
static void test_capture_args_values(void **state)
{
    const char *args[] = {"--display", "fb:/dev/fb1", "-o", "s", "--positions", "3",
                          "--lens-fov", "200", "--size", "640x480", "--pixel-format", "YUYV",
                          "--angles", "0,90", "--interval", "2", "-q", "--mains", "50", NULL};
    const char *old[] = {"--display", "none", "--output", "s", "--fov", "150", "--format",
                         "GREY", "--screen", "800x600", NULL};
    (void)state;
    assert_int_equal(parse(args), -1);
    assert_int_equal(a.screen.kind, EIGCAL_SCREEN_FB);
    assert_string_equal(a.screen.path, "/dev/fb1");
    assert_int_equal(a.mains, 50);
    assert_string_equal(o.outdir, "s");
    assert_int_equal(o.positions, 3);
    assert_true(o.fov == 200.0);
    assert_int_equal(a.req_w, 640);
    assert_int_equal(a.req_h, 480);
    assert_int_not_equal(a.fourcc, 0);
    assert_int_equal(o.nangles, 2);
    assert_true(o.interval == 2.0);
    assert_int_equal(a.quiet, 1);
    assert_string_equal(a.device, "/dev/video0");
    assert_int_equal(parse(old), -1);
    assert_int_equal(a.screen.kind, EIGCAL_SCREEN_NONE);
    assert_int_equal(a.mains, 0);
    assert_true(o.fov == 150.0);
    assert_int_not_equal(a.fourcc, 0);
    assert_int_equal(a.screen_w, 800);
    assert_int_equal(a.quiet, 0);
}

/* Bad values, missing required options and options of another mode are usage errors. */
static void test_capture_args_usage_errors(void **state)
{
    const char *bad_fov[] = {"--display", "none", "-o", "s", "--lens-fov", "0", NULL};
    const char *bad_size[] = {"--display", "none", "-o", "s", "--size", "640X480", NULL};
    const char *no_out[] = {"--display", "none", NULL};
    const char *no_screen[] = {"-o", "s", NULL};
    const char *interval[] = {"--display", "none", "-o", "s", "--interval", "1", NULL};
    const char *screen_fb[] = {"--display", "fb:/dev/fb0", "-o", "s", "--screen", "800x600",
                               NULL};
    const char *cov[] = {"--display", "none", "-o", "s", "--no-feedback", "--coverage", "c.png",
                         NULL};
    const char *fov[] = {"--display", "none", "-o", "s", "--lens-fov", "190", "--no-feedback",
                         NULL};
    const char *mains[] = {"--display", "none", "-o", "s", "--mains", "55", NULL};
    const char *screen_drm[] = {"--display", "drm:/dev/dri/card0", "-o", "s", "--screen",
                                "800x600", NULL};
    const char *bad_display[] = {"--display", "vga:0", "-o", "s", NULL};
    (void)state;
    assert_int_equal(parse(mains), 2);
    assert_int_equal(parse(screen_drm), 2);
    assert_int_equal(parse(bad_display), 2);
    assert_int_equal(parse(bad_fov), 2);
    assert_int_equal(parse(bad_size), 2);
    assert_int_equal(parse(no_out), 2);
    assert_int_equal(parse(no_screen), 2);
    assert_int_equal(parse(interval), 2);
    assert_int_equal(parse(screen_fb), 2);
    assert_int_equal(parse(cov), 2);
    assert_int_equal(parse(fov), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_capture_args_values),
        cmocka_unit_test(test_capture_args_usage_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
