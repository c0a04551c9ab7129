/*
 * host/io/calib_io.h: the calibration file (JSON, README.md "File formats") through jansson.
 *
 *   {"format": "eigcal-calibration", "version": 1,
 *    "image": {"width": 640, "height": 480},
 *    "model": {"projection": "stereographic", "f0": 150.0, "u0": 317.9, "v0": 239.9,
 *              "f": 146.5, "a": [-0.018, 0.0093]},
 *    "fit": {"constraints": "cpo", "degree": 2, "iterations": 14, "stop": "converged",
 *            "ortho": "plain" | "common-skew" | "down-weighted", "skew_deg": .., "skew_se_deg": ..,
 *            "weighting": "variance", "gamma": [g1, g2, g3],
 *            "cost": {"J1": .., "J2": .., "J3": ..}, "cost_initial": {...},
 *            "lines": n, "points": n, "groups": n, "ortho_pairs": n, "rejected_lines": n,
 *            "degenerate": true, "degenerate_reason": ".."},     (only when degenerate)
 *    "std": {"u0": .., "v0": .., "f": .., "a": [..]},
 *    "coverage": {"theta_min_deg": .., "theta_max_deg": .., "valid_theta_max_deg": ..,
 *                 "valid_r_max": ..},
 *    "residuals": {"rms_px": .., "median_px": .., "max_px": .., "rms_rad": ..},
 *    "consistency": {"sigma_px": .., "J1": {"cost", "dof", "leverage", "expected", "ratio"},
 *                    "J2": {..}, "J3": {..}},                     (terms in use only)
 *    "std_resampled": {"u0": .., "v0": .., "f": .., "a": [..]},  (the shape of "std")
 *    "resampled": {"unit": "position" | "pair" | "skipped", "n": .., "failed": ..},
 *    "bow": {"positions": [{"position", "bow_px", "se_px", "rms_px", "z"}, ...]},
 *    "r_theta": [[theta_deg, r_px, r_std_px, r_std_resampled_px, extrapolated], ...],
 *    "warnings": ["..."],
 *    "tool": "eigcal-calibrate 0.1.0", "input": "path"}
 *
 * "format", "image" and "model" are the contract: a reader needs nothing else, and
 * eigcal_calib_read insists on nothing else. The other sections are what eigcal-calibrate
 * records; each is read when present (has_* tells which were), and within a section every
 * key is optional (a missing number reads as NaN, a missing count as -1, a missing string
 * as ""). A key that is present with the wrong type or value is an error. Unknown keys are
 * ignored, so a newer tool's extra fields do not break older readers; informational strings
 * longer than their field are cut (at a UTF-8 boundary) rather than refused.
 *
 * r_theta rows have 3 columns (older files, and c.r_theta_columns = 3) or 5: the two
 * standard deviations of r (analytic from the covariance, resampled by the jackknife; null
 * when unknown) and whether r there is extrapolated (true/false: theta outside the range
 * the data covered). Either is read; the writer writes c.r_theta_columns columns.
 *
 * Non-finite numbers: JSON has none. The model must be finite (the writer refuses
 * otherwise); a non-finite number in an optional section (a standard deviation that could
 * not be estimated, a cost term not used) is written as null and read back as NaN.
 *
 *   struct eigcal_calib c;
 *   char err[512];
 *   if (eigcal_calib_read("calib.json", &c, err, sizeof err) != 0) {
 *       fprintf(stderr, "eigcal-lut: error: %s\n", err);  ("calib.json: model.f must be ...")
 *       return 1;
 *   }
 *   use c.model, c.width, c.height
 *
 *   eigcal_calib_init(&c);  fill in fields, set has_fit etc.
 *   eigcal_calib_write("out/calib.json", &c, err, sizeof err);   (atomic)
 *
 * struct eigcal_calib is about 50 kB (the fixed warning and r_theta arrays): fine on a host
 * stack, or make it static.
 */
#ifndef EIGCAL_HOST_CALIB_IO_H
#define EIGCAL_HOST_CALIB_IO_H

#include <stddef.h>
#include <stdint.h>
#include "eigcal/model.h"

#define EIGCAL_CALIB_FORMAT "eigcal-calibration"
#define EIGCAL_CALIB_VERSION 1        /* the version this code writes and the newest it reads */
#define EIGCAL_CALIB_MAX_WARNINGS 64  /* warnings kept; more in a file are dropped */
#define EIGCAL_CALIB_WARNING_LEN 512  /* bytes per warning including the NUL (longer: cut) */
#define EIGCAL_CALIB_MAX_RTHETA 400   /* rows of the r_theta table (more in a file: error) */
/* Largest calibration file read or parsed: 1 MiB. The biggest file the writer can make (400
 * r_theta rows, 64 warnings of 512 bytes, a 4 kB input path) is about 80 kB; jansson needs
 * about 20 times the text for a file of small numbers (a 28 MB array took 548 MB, 1 MiB
 * 22 MB), so parsing stays in tens of MB whatever the file holds. A larger file is refused before it is parsed. */
#define EIGCAL_CALIB_MAX_BYTES ((size_t)1 << 20)

/* The "fit" section: how the model was obtained. */
struct eigcal_calib_fit {
    char constraints[16];   /* letters of the terms used: "c", "cp", "cpo", ... */
    int degree;             /* K */
    int iterations;         /* Levenberg-Marquardt iterations */
    char stop[32];          /* why the iteration ended: "converged", "max_iterations", ... */
    char weighting[32];     /* how gamma was chosen: "variance", "fixed", ... */
    double gamma[3];        /* weights of J1, J2, J3 (eq. 43) */
    double cost[3];         /* final J1, J2, J3 */
    double cost_initial[3]; /* J1, J2, J3 at the starting model */
    int lines, points, groups, ortho_pairs, rejected_lines;
    /* 1: written although the data do not determine the lens (eigcal-calibrate
     * --allow-degenerate); "degenerate": true and "degenerate_reason" in the file, both
     * left out when 0 */
    int degenerate;
    char degenerate_reason[512];
    /* How the orthogonal pairs were treated ("plain", "common-skew", "down-weighted"; "":
     * left out) and the skew of the pairs at the result, degrees (angle - 90; NaN: left out) */
    char ortho[24];
    double skew_deg, skew_se_deg;
};

/* The "std" section: standard deviations of the parameters (same units as the model). */
struct eigcal_calib_std {
    double u0, v0, f;
    double a[EIGCAL_MAX_DEGREE]; /* model.degree entries used */
};

/* The "coverage" section: what the data reached. */
struct eigcal_calib_coverage {
    double theta_min_deg, theta_max_deg; /* incidence angles covered by the lines */
    double valid_theta_max_deg;          /* end of the model's monotone branch */
    double valid_r_max;                  /* its radius, px */
};

/* The "residuals" section: distances of the points from their fitted lines. */
struct eigcal_calib_residuals {
    double rms_px, median_px, max_px; /* in the image, px */
    double rms_rad;                   /* ray-to-plane angle, rad */
};

/* The "consistency" section: each cost against its chi-square expectation under the
 * estimated point noise (host/calib/diagnose.h, struct eigcal_consistency). */
struct eigcal_calib_consistency {
    double sigma_px;       /* point noise used */
    int used[3];           /* 1: term Ji is written / was read */
    double cost[3], dof[3], leverage[3], expected[3], ratio[3];
};

/* The "resampled" section: how std_resampled was obtained. */
struct eigcal_calib_resampled {
    char unit[16];         /* "position", "pair" or "skipped" */
    int n, failed;         /* replicates used and failed (-1: left out) */
};

#define EIGCAL_CALIB_MAX_BOW 256 /* positions in the "bow" section (more in a file: dropped) */

/* One entry of "bow"."positions": the pooled bow of the lines of one position. */
struct eigcal_calib_bow {
    int position;
    double bow_px, se_px, rms_px, z;
};

struct eigcal_calib {
    int version;                /* as read (EIGCAL_CALIB_VERSION when written) */
    int width, height;          /* image size, px */
    struct eigcal_model model;  /* the contract */
    int has_fit, has_std, has_coverage, has_residuals; /* 1: the section is written / was read */
    struct eigcal_calib_fit fit;
    struct eigcal_calib_std std;
    struct eigcal_calib_coverage coverage;
    struct eigcal_calib_residuals residuals;
    int has_consistency, has_std_resampled, has_resampled; /* as has_fit */
    struct eigcal_calib_consistency consistency;
    struct eigcal_calib_std std_resampled;  /* NaN: unknown */
    struct eigcal_calib_resampled resampled;
    int nbow;                   /* entries of bow (0: the section is left out) */
    struct eigcal_calib_bow bow[EIGCAL_CALIB_MAX_BOW];
    int n_r_theta;              /* rows of r_theta (0: the section is left out) */
    int r_theta_columns;        /* 3 or 5 (written; as read: 5 when any row had 5) */
    /* theta_deg, r_px, r_std_px, r_std_resampled_px (NaN: unknown), extrapolated (1 or 0;
     * NaN: unknown); columns past r_theta_columns are NaN */
    double r_theta[EIGCAL_CALIB_MAX_RTHETA][5];
    int nwarnings;              /* 0: the section is left out */
    char warnings[EIGCAL_CALIB_MAX_WARNINGS][EIGCAL_CALIB_WARNING_LEN];
    char tool[64];              /* "eigcal-calibrate 0.1.0" ("": left out) */
    char input[4096];           /* the input path ("": left out) */
};

/* Everything empty: version 1, sizes 0, a stereographic degree-0 model with every number
 * 0 (not valid until filled in), no optional sections, numbers NaN, counts -1. */
void eigcal_calib_init(struct eigcal_calib *c);

/* Append a warning (printf-style; cut at EIGCAL_CALIB_WARNING_LEN - 1 bytes). Returns 0, or
 * -ENOSPC when EIGCAL_CALIB_MAX_WARNINGS are already there (the warning is dropped). */
int eigcal_calib_add_warning(struct eigcal_calib *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Read and check a calibration file. Requires "format" == "eigcal-calibration", a
 * "version" (if present) of at most EIGCAL_CALIB_VERSION, "image" with positive integer
 * width and height, and "model" with a known "projection", positive "f0" and "f", finite
 * "u0" and "v0" and an array "a" (may be empty or missing) of at most EIGCAL_MAX_DEGREE
 * numbers, the whole passing eigcal_model_check. The file must be a regular file (or a pipe)
 * of at most EIGCAL_CALIB_MAX_BYTES, and so must the text given to eigcal_calib_parse.
 * Returns 0, or -EINVAL for a bad file (err filled as "PATH: KEY ..." or
 * "PATH:LINE:COLUMN: ..." for JSON syntax), or the -errno of eigcal_file_read_max (-ENOENT,
 * -EISDIR, -ENODEV, -EFBIG, -ENOMEM, ...) with its message. On failure *c is the
 * eigcal_calib_init state. */
int eigcal_calib_read(const char *path, struct eigcal_calib *c, char *err, size_t errlen);

/* The same from JSON text in memory; name stands for the path in messages. Returns 0 or
 * -EINVAL (text too long, not JSON, not a valid calibration) with err filled. */
int eigcal_calib_parse(const char *text, size_t len, const char *name, struct eigcal_calib *c,
                       char *err, size_t errlen);

/* The JSON text of c (2-space indent, doubles with 17 significant digits so they read back
 * exactly, a final newline), malloc'ed into *text. Returns 0, or -EINVAL (model
 * invalid or non-finite, size or counts out of range) or -ENOMEM, with err filled. */
int eigcal_calib_format(const struct eigcal_calib *c, char **text, char *err, size_t errlen);

/* Write c to path atomically (temporary file in the same folder, then rename). Returns 0
 * or a negative errno (those of eigcal_calib_format, the -errno of the write) with err
 * filled; a failure leaves no partial file. */
int eigcal_calib_write(const char *path, const struct eigcal_calib *c, char *err,
                       size_t errlen);

/* 64-bit FNV-1a of len bytes (offset basis 0xcbf29ce484222325, prime 0x100000001b3): the
 * tag the LUT tool puts on tables made from a calibration file. */
uint64_t eigcal_calib_hash_bytes(const void *data, size_t len);

/* The same hash of the whole file at path, into *hash. Returns 0 or -errno (-ENODEV for a
 * device, -EISDIR, -EFBIG beyond EIGCAL_CALIB_MAX_BYTES). */
int eigcal_calib_hash_file(const char *path, uint64_t *hash);

#endif
