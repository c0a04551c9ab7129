/* host/calib/tool.c: the shared steps of the tools (host/calib/tool.h). */
#include "host/calib/tool.h"

#include "host/extract/extract.h"
#include "host/io/lut_check.h"
#include "host/util/cli.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

int eigcal_tool_read_calib(const char *tool, const char *path, struct eigcal_calib *c)
{
    char err[4200];
    if (eigcal_calib_read(path, c, err, sizeof err) == 0)
        return 0;
    fprintf(stderr, "%s: error: %s\n", tool, err);
    return 1;
}

int eigcal_tool_read_lines(const char *tool, const char *input, int quiet,
                           struct eigcal_lineset *ls)
{
    struct stat st;
    char err[4200];
    memset(ls, 0, sizeof *ls);
    if (stat(input, &st) != 0) {
        fprintf(stderr, "%s: error: cannot open %s: %s\n", tool, input, strerror(errno));
        return 1;
    }
    if (S_ISDIR(st.st_mode)) {
        struct eigcal_extract_options eo;
        struct eigcal_extract_report er;
        int rc;
        eigcal_extract_options_default(&eo);
        memset(&er, 0, sizeof er);
        if (!quiet) fprintf(stderr, "%s: extracting lines from session %s\n", tool, input);
        rc = eigcal_extract_session(input, &eo, ls, &er, err, sizeof err);
        if (rc == 0 && er.warning[0] && !quiet)
            fprintf(stderr, "%s: warning: %s\n", tool, er.warning);
        eigcal_extract_report_free(&er);
        if (rc == 0)
            return 0;
        eigcal_lineset_free(ls);
    } else if (eigcal_lineset_read(input, ls, err, sizeof err) == 0) {
        return 0;
    }
    fprintf(stderr, "%s: error: %s\n", tool, err);
    return 1;
}

int eigcal_tool_max_bytes(const char *tool, const char *v, size_t *max_bytes)
{
    if (eigcal_lut_parse_bytes(v, max_bytes) == 0)
        return 0;
    return eigcal_cli_usage_error(tool, "--max-bytes must be a positive byte count (e.g. "
                                        "67108864 or 64M)", v);
}

int eigcal_tool_output_option(const char *tool, const char *opt, const char *v,
                              const char **json, const char **report)
{
    int is_json = strcmp(opt, "--json") == 0;
    return eigcal_cli_text(tool, opt, v, is_json ? "a file name" : "a folder",
                           is_json ? json : report);
}

int eigcal_tool_check_outputs(const char *tool, const char *json, const char *report)
{
    char err[4200];
    if ((json && eigcal_output_check(json, 0, err, sizeof err) != 0) ||
        (report && eigcal_output_check(report, 1, err, sizeof err) != 0)) {
        fprintf(stderr, "%s: error: %s\n", tool, err);
        return 1;
    }
    return 0;
}

void eigcal_tool_meta(struct eigcal_validate_meta *meta, const char *tool, const char *calib_path,
                      const char *input_path, int width, int height)
{
    meta->tool = tool;
    meta->calib_path = calib_path;
    meta->input_path = input_path;
    meta->width = width;
    meta->height = height;
}

int eigcal_tool_write_outputs(const char *tool, int kind, const void *result,
                              const struct eigcal_validate_meta *meta, const char *json,
                              const char *report, char plots[2][EIGCAL_TOOL_PATH_LEN])
{
    static const char *const names[2][2] = {
        {"straightness_theta.png", "straightness_position.png"}, {"rdiff.png", "map.png"}};
    const struct eigcal_validate_result *v = result;
    const struct eigcal_compare_result *c = result;
    struct eigcal_outfile out[3];
    char err[4200];
    int n = 0, rc = 0, k;

    memset(out, 0, sizeof out);
    if (json) {
        out[n].path = json;
        rc = kind == EIGCAL_TOOL_VALIDATION ? eigcal_validate_json(v, meta, &out[n], err, sizeof err)
                                            : eigcal_compare_json(c, meta, &out[n], err, sizeof err);
        n++;
    }
    for (k = 0; report && k < 2 && rc == 0; k++) {
        snprintf(plots[k], EIGCAL_TOOL_PATH_LEN, "%s/%s", report, names[kind][k]);
        out[n].path = plots[k];
        if (kind == EIGCAL_TOOL_VALIDATION)
            rc = k == 0 ? eigcal_validate_plot_theta(v, meta, &out[n], err, sizeof err)
                        : eigcal_validate_plot_position(v, meta, &out[n], err, sizeof err);
        else
            rc = k == 0 ? eigcal_compare_plot_rdiff(c, meta, &out[n], err, sizeof err)
                        : eigcal_compare_plot_map(c, meta, &out[n], err, sizeof err);
        n++;
    }
    if (rc == 0)
        rc = eigcal_outfiles_commit(out, n, report, err, sizeof err);
    eigcal_outfiles_free(out, n);
    if (rc == 0)
        return 0;
    fprintf(stderr, "%s: error: %s\n", tool, err);
    return 1;
}

int eigcal_tool_finish(const char *json, const char *report,
                       char plots[2][EIGCAL_TOOL_PATH_LEN], int verdict, const char *why)
{
    if (json) printf("wrote %s\n", json);
    if (report) printf("wrote %s and %s\n", plots[0], plots[1]);
    printf("verdict: %s (%s)\n", verdict < 0 ? "none" : verdict ? "PASS" : "FAIL", why);
    return verdict == 0 ? 1 : 0;
}

void eigcal_tool_band_label(int k, char *buf, size_t len)
{
    double lo, hi;
    eigcal_validate_band_range(k, &lo, &hi);
    snprintf(buf, len, "theta %g-%g deg", lo, hi);
}
