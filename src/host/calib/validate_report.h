/*
 * host/calib/validate_report.h: the outputs of eigcal-validate and eigcal-compare: the JSON
 * results, the plots (cairo) and the pass/fail verdict, built in memory and written all or
 * nothing.
 *
 *   struct eigcal_validate_meta meta = eigcal_validate_meta_default();
 *   meta.calib_path = "calib.json"; meta.input_path = "held.lines"; meta.max_rms_px = 0.5;
 *   struct eigcal_outfile out[3];
 *   eigcal_validate_json(&v, &meta, &out[0], err, sizeof err);          (out[0].path set by you)
 *   eigcal_validate_plot_theta(&v, &meta, &out[1], err, sizeof err);
 *   eigcal_validate_plot_position(&v, &meta, &out[2], err, sizeof err);
 *   eigcal_outfiles_write(out, 3, err, sizeof err);                       (all or none)
 *   eigcal_outfiles_free(out, 3);
 *
 * Files of --report DIR:
 *   eigcal-validate: straightness_theta.png (each line's RMS straightness as a segment over
 *     the theta range its points cover, coloured by position, the RMS per theta band as a
 *     step line, the --max-rms threshold dashed; 1000 x 650 px) and straightness_position.png
 *     (RMS and max per position as bars and markers, both thresholds dashed; 1000 x 650 px).
 *   eigcal-compare: rdiff.png (r_B(theta) - r_A(theta) over the common theta range, and the
 *     RMS and max image difference per theta band; 1000 x 650 px) and map.png (the A -> B
 *     difference over the image grid in colour, grey outside the common field, both
 *     principal points; the image scaled to 800 px across, plus a colour bar).
 *
 * Functions returning int give 0, or a negative errno (host/util/errors.h: -ENOMEM, -EIO for a
 * cairo failure, -EINVAL for a bad path, the -errno of the file system, -ENOENT for a missing
 * folder) with a message in err (errlen bytes, may be NULL); the verdicts are values.
 */
#ifndef EIGCAL_HOST_VALIDATE_REPORT_H
#define EIGCAL_HOST_VALIDATE_REPORT_H

#include <stddef.h>
#include "host/calib/validate.h"

/* One output: where it goes and its bytes (malloc'ed; free with eigcal_outfiles_free). */
struct eigcal_outfile {
    const char *path;   /* set by the caller before eigcal_outfiles_write */
    unsigned char *data;
    size_t len;
};

/* What the outputs name besides the numbers. Thresholds <= 0 or NaN: not given. */
struct eigcal_validate_meta {
    const char *tool;        /* "eigcal-validate 0.1.0" */
    const char *calib_path;  /* the calibration (A for compare) */
    const char *input_path;  /* the lines or session (B's calibration for compare) */
    int width, height;       /* image size */
    double max_rms_px, max_px;
};
struct eigcal_validate_meta eigcal_validate_meta_default(void);

/* The verdict of a validation against the thresholds of meta: 1 pass, 0 fail, -1 no
 * threshold given. why (may be NULL) receives a one-line reason ("rms 0.61 px > 0.5 px"). */
int eigcal_validate_verdict(const struct eigcal_validate_result *v, const struct eigcal_validate_meta *meta,
                            char *why, size_t whylen);
/* The same for a comparison (meta.max_px against the overall max). */
int eigcal_compare_verdict(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                           char *why, size_t whylen);

/* JSON ("format": "eigcal-validation" / "eigcal-comparison", version 1) of the result,
 * with every number the table prints (nulls for what has no value), into out->data. */
int eigcal_validate_json(const struct eigcal_validate_result *v, const struct eigcal_validate_meta *meta,
                         struct eigcal_outfile *out, char *err, size_t errlen);
int eigcal_compare_json(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                        struct eigcal_outfile *out, char *err, size_t errlen);

/* The plots above, as PNG bytes in out->data. */
int eigcal_validate_plot_theta(const struct eigcal_validate_result *v, const struct eigcal_validate_meta *meta,
                               struct eigcal_outfile *out, char *err, size_t errlen);
int eigcal_validate_plot_position(const struct eigcal_validate_result *v,
                                  const struct eigcal_validate_meta *meta, struct eigcal_outfile *out,
                                  char *err, size_t errlen);
int eigcal_compare_plot_rdiff(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                              struct eigcal_outfile *out, char *err, size_t errlen);
int eigcal_compare_plot_map(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                            struct eigcal_outfile *out, char *err, size_t errlen);

/* Write n files all or nothing: each to a temporary name beside it first, then every one
 * renamed into place; on any failure the temporaries and the files already renamed are
 * removed (a file that existed before is then gone too: the caller checks the outputs
 * first, see eigcal_output_check). */
int eigcal_outfiles_write(const struct eigcal_outfile *files, int n, char *err, size_t errlen);
void eigcal_outfiles_free(struct eigcal_outfile *files, int n);

/* The end of a run: create folder dir when it is not NULL (the report folder,
 * eigcal_output_mkdir), then eigcal_outfiles_write; a folder created here is removed again
 * when the write fails. 0 or -errno with err. */
int eigcal_outfiles_commit(const struct eigcal_outfile *files, int n, const char *dir,
                           char *err, size_t errlen);

/* Before any work: a file path whose folder exists and is writable and that is not a folder
 * itself (is_dir 0), or a folder that exists writable or can be created in a writable
 * parent (is_dir 1; nothing is created here). 0, or -errno with err naming the path. */
int eigcal_output_check(const char *path, int is_dir, char *err, size_t errlen);

/* Create folder dir if missing (its parent must exist). *created = 1 when it was made here
 * (so the caller can remove it after a failure). 0 or -errno with err. */
int eigcal_output_mkdir(const char *dir, int *created, char *err, size_t errlen);

#endif
