/*
 * host/calib/tool.h: what several tools in tools/ do alike once their options are read:
 * read the calibration file they were given, read a lines file or a session folder, and
 * write and announce the JSON file and plots of eigcal-validate and eigcal-compare. Each
 * prints its own errors as "TOOL: error: ..." on stderr and returns an exit status, so that
 * a tool's main() stays a list of steps:
 *
 *   static struct eigcal_calib calib;
 *   if (eigcal_tool_read_calib(TOOL, path, &calib) != 0) return 1;
 *
 * (The option loop and the usage errors are host/util/cli.h; this file needs the file
 * formats and the validation reports, which util cannot link.)
 */
#ifndef EIGCAL_HOST_TOOL_H
#define EIGCAL_HOST_TOOL_H

#include <stddef.h>

#include "host/calib/validate_report.h"
#include "host/io/calib_io.h"
#include "host/io/lines_io.h"

/* The calibration file path into c. Returns 0, or 1 after printing the reader's error. */
int eigcal_tool_read_calib(const char *tool, const char *path, struct eigcal_calib *c);

/* A lines file, or the lines of a session folder (extracted with the default options, as
 * eigcal-calibrate does; "extracting lines from session DIR" and the extraction's warning
 * on stderr unless quiet). Returns 0 with ls to free (eigcal_lineset_free), or 1 after
 * printing the error (ls then holds nothing). */
int eigcal_tool_read_lines(const char *tool, const char *input, int quiet,
                           struct eigcal_lineset *ls);

/* --max-bytes N for tool: the byte count (eigcal_lut_parse_bytes) into *max_bytes. Returns
 * 0, or 2 after printing a usage error. */
int eigcal_tool_max_bytes(const char *tool, const char *v, size_t *max_bytes);

/* The table entries (host/util/cli.h) of --json FILE and --report DIR, the outputs of
 * eigcal-validate and eigcal-compare, both with id ID: pass cli.arg and cli.value to
 * eigcal_tool_output_option when eigcal_cli_next returns ID. */
#define EIGCAL_TOOL_OUTPUT_OPTIONS(ID)                                                       \
    {"--json", NULL, 1, (ID), "--json needs a file name"},                                   \
    {"--report", NULL, 1, (ID), "--report needs a folder"}

/* Option opt of those two with value v into *json or *report. Returns 0, or 2 after the
 * usage error for an empty value (eigcal_cli_text). */
int eigcal_tool_output_option(const char *tool, const char *opt, const char *v,
                              const char **json, const char **report);

/* Before any work: --json FILE and --report DIR (either may be NULL) can be written
 * (eigcal_output_check). Returns 0, or 1 after printing the error. */
int eigcal_tool_check_outputs(const char *tool, const char *json, const char *report);

/* The outputs of eigcal-validate and eigcal-compare. */
enum { EIGCAL_TOOL_VALIDATION, EIGCAL_TOOL_COMPARISON };

#define EIGCAL_TOOL_PATH_LEN 4200

/* The names and the image size of meta (its thresholds are kept). */
void eigcal_tool_meta(struct eigcal_validate_meta *meta, const char *tool, const char *calib_path,
                      const char *input_path, int width, int height);

/* The JSON file json and the two plots in folder report (either may be NULL) of result, a
 * struct eigcal_validate_result (kind EIGCAL_TOOL_VALIDATION: straightness_theta.png and
 * straightness_position.png) or a struct eigcal_compare_result (EIGCAL_TOOL_COMPARISON:
 * rdiff.png and map.png), all or nothing (eigcal_outfiles_commit). The plots' paths go to
 * plots. Returns 0, or 1 after printing the error. */
int eigcal_tool_write_outputs(const char *tool, int kind, const void *result,
                              const struct eigcal_validate_meta *meta, const char *json,
                              const char *report, char plots[2][EIGCAL_TOOL_PATH_LEN]);

/* The last lines of those tools on stdout: "wrote JSON", "wrote PLOT1 and PLOT2" for what
 * was asked, then "verdict: PASS|FAIL|none (WHY)" for verdict 1, 0, -1. Returns the exit
 * status: 1 for a failed verdict, else 0. */
int eigcal_tool_finish(const char *json, const char *report,
                       char plots[2][EIGCAL_TOOL_PATH_LEN], int verdict, const char *why);

/* "theta LO-HI deg", the label of theta band k (eigcal_validate_band_range), into buf. */
void eigcal_tool_band_label(int k, char *buf, size_t len);

#endif
