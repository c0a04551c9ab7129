/*
 * host/io/lines_io.h: the lines file ("eigcal-lines 1", README.md "File formats") in memory, its reader,
 * its writer and a builder for programs that generate lines.
 *
 *   eigcal-lines 1
 *   image 640 480
 *   group 0 position=0 angle=0
 *   group 2 position=0 angle=90
 *   ortho 0 2
 *   line 0 5
 *   312.25 101.50
 *   ...
 *
 * A struct eigcal_lineset owns its arrays; eigcal_lineset_view() lends them to the core as
 * a struct eigcal_lines (eigcal/cost.h), whose line_group and ortho hold group INDICES
 * 0..ngroups-1 (in order of declaration), while the file speaks of group IDs: group_id[g]
 * is the ID the file gave group index g.
 *
 * Reading:
 *   struct eigcal_lineset ls;
 *   char err[512];
 *   if (eigcal_lineset_read("lines.txt", &ls, err, sizeof err) != 0) {
 *       fprintf(stderr, "eigcal-calibrate: error: %s\n", err);   ("lines.txt:17: ...")
 *       return 1;
 *   }
 *   struct eigcal_lines L = eigcal_lineset_view(&ls);
 *   ...
 *   eigcal_lineset_free(&ls);
 *
 * Building:
 *   eigcal_lineset_init(&ls, 640, 480);
 *   int g0 = eigcal_lineset_add_group(&ls, 0, "position=0 angle=0");
 *   int g1 = eigcal_lineset_add_group(&ls, 2, "position=0 angle=90");
 *   eigcal_lineset_add_ortho(&ls, g0, g1);
 *   eigcal_lineset_add_line(&ls, g0, n, xy);
 *   eigcal_lineset_write("lines.txt", &ls, err, sizeof err);
 *
 * What the reader accepts (anything else is an error naming the file and line):
 * - '#' starts a comment anywhere; blank lines are skipped; CRLF or LF line ends.
 * - The first record is the header "eigcal-lines 1" (a newer version is refused with a
 *   message to update eigcal), then "image W H" (positive integers) before any group,
 *   ortho or line record.
 * - "group ID [key=value ...]": ID a non-negative integer, unique; the text after the ID
 *   is kept verbatim (trimmed) in group_attrs.
 * - "ortho A B": two declared, distinct group IDs; a pair may appear once (in either order).
 * - "line G N" then exactly N rows "x y": G a declared group ID or -1, N >= 3. A shortfall
 *   is reported at the "line" record, a surplus row at that row. Coordinates must be finite
 *   decimal numbers (no trailing junk, no overflow like 1e400, no nan/inf); they may lie
 *   outside the image.
 * - At least 3 lines in total.
 * Numbers are parsed with strtod/strtol in the C locale the tools run in. The reader is
 * linear in the file size. eigcal_lineset_read takes a regular file or a pipe of at most
 * EIGCAL_LINES_MAX_BYTES (a directory, a device or a larger file is refused, naming the size
 * and the limit).
 *
 * Functions returning int give 0 on success (or an index, where stated) and a negative value
 * on failure; those with err write a message of at most errlen bytes into it (err may be
 * NULL). On failure the lineset given to read/parse is left empty (freed), never half-full.
 */
#ifndef EIGCAL_HOST_LINES_IO_H
#define EIGCAL_HOST_LINES_IO_H

#include <stddef.h>
#include "eigcal/cost.h"

#define EIGCAL_LINES_VERSION 1 /* the format version this code reads and writes */
#define EIGCAL_LINES_MIN_POINTS 3 /* points per line the reader requires */
#define EIGCAL_LINES_MIN_LINES 3  /* lines per file the reader requires */
/* Largest lines file eigcal_lineset_read accepts: 1 GiB. 10^6 lines of 20 points (far more
 * than any calibration needs; 10^4 lines of 20 points take 7.6 MB) are about 760 MB of text,
 * and the parsed set needs less than the text (16 bytes a point), so a read stays below
 * about 2 GB of memory. A bigger file, or /dev/zero, is refused before it is read. */
#define EIGCAL_LINES_MAX_BYTES ((size_t)1 << 30)

struct eigcal_lineset {
    int width, height;    /* image size, px */
    int npoints, nlines, ngroups, northo;
    double *xy;           /* 2 * npoints: x0 y0 x1 y1 ... */
    int *line_start;      /* nlines + 1 offsets into the points, line_start[nlines] = npoints */
    int *line_group;      /* nlines group indices, or -1 */
    int *ortho;           /* 2 * northo group indices */
    int *group_id;        /* ngroups: the file's ID of each group index */
    char **group_attrs;   /* ngroups NUL-terminated strings (maybe ""), owned */
    /* Builder state: capacities and the ID / pair lookup tables. Do not touch. */
    size_t cap_points, cap_lines, cap_groups, cap_ortho;
    int *group_hash;      /* open addressing: group index + 1, 0 = empty */
    int *ortho_hash;      /* open addressing: pair index + 1, 0 = empty */
    size_t group_hash_cap, ortho_hash_cap;
};

/* An empty set for an image of width x height (no allocation; any values are accepted here,
 * the writer and reader insist on positive ones). */
void eigcal_lineset_init(struct eigcal_lineset *ls, int width, int height);

/* Release everything and leave ls empty (as after init with 0 x 0). ls may be NULL. */
void eigcal_lineset_free(struct eigcal_lineset *ls);

/* Declare group `id` (>= 0) with attribute text attrs (may be NULL or ""; no newlines and
 * no '#', which the file could not hold; stored with surrounding blanks trimmed). Returns the new group's index, -EEXIST for a
 * duplicate id, -EINVAL for a bad id or attrs, -ENOMEM. */
int eigcal_lineset_add_group(struct eigcal_lineset *ls, int id, const char *attrs);

/* The index of group `id`, or -ENOENT when no group has that ID. */
int eigcal_lineset_group_index(const struct eigcal_lineset *ls, int id);

/* The "position=P" attribute of group index g (a whitespace-separated token; P a decimal
 * integer 0..10^9 with nothing after it), or -1 when g is out of range or has none (a value,
 * not an error: extraction writes it, the diagnostics and validation group by it). */
int eigcal_lineset_group_position(const struct eigcal_lineset *ls, int g);

/* Mark group indices a and b orthogonal. Returns 0, -EINVAL (out of range or a == b),
 * -EEXIST (the pair, in either order, is already there), -ENOMEM. */
int eigcal_lineset_add_ortho(struct eigcal_lineset *ls, int a, int b);

/* Append a line of n points xy[2*i], xy[2*i+1] in group index `group` (or -1). Returns the
 * new line's index, -EINVAL (bad group, n < EIGCAL_LINES_MIN_POINTS, NULL xy), -EDOM (a
 * non-finite coordinate), -ENOMEM. */
int eigcal_lineset_add_line(struct eigcal_lineset *ls, int group, int n, const double *xy);

/* Drop the groups with fewer than min_lines lines: their lines become ungrouped (-1), the
 * ortho pairs naming them go, the other groups keep their order (indices are renumbered).
 * The core needs this before the parallel term: eigcal_lines_check refuses more groups than
 * lines, and eigcal_cost_eval a parallel group of fewer than 2 lines (EIGCAL_EDATA), while
 * a lines file may declare a family that yielded no lines. Returns the number of groups
 * removed, or -ENOMEM (ls unchanged). */
int eigcal_lineset_prune_groups(struct eigcal_lineset *ls, int min_lines);

/* The core's view of ls (pointers into ls: valid until ls changes or is freed). */
struct eigcal_lines eigcal_lineset_view(const struct eigcal_lineset *ls);

/* Parse the lines file text[0..len) into ls (which need not be initialised; any content is
 * overwritten without being freed). name is used in messages ("name:LINE: ..."). Returns 0,
 * -EINVAL for a malformed file or -ENOMEM, with err filled. */
int eigcal_lineset_parse(const char *text, size_t len, const char *name,
                         struct eigcal_lineset *ls, char *err, size_t errlen);

/* Read and parse the file at path (as eigcal_lineset_parse, with name = path). Returns 0,
 * the codes of eigcal_lineset_parse, or those of eigcal_file_read_max (-ENOENT for a missing
 * file, -EISDIR, -ENODEV, -EFBIG for one over EIGCAL_LINES_MAX_BYTES), with err filled. */
int eigcal_lineset_read(const char *path, struct eigcal_lineset *ls, char *err, size_t errlen);

/* Format ls as file text: a malloc'ed NUL-terminated string in *text (length in *len, may be
 * NULL). Coordinates are printed in the shortest of %.15g, %.16g, %.17g that reads back to
 * the same double, so read(write(ls)) reproduces every coordinate exactly. Returns 0, or
 * -EINVAL (an inconsistent or non-finite set) or -ENOMEM, with err filled. */
int eigcal_lineset_format(const struct eigcal_lineset *ls, char **text, size_t *len, char *err,
                          size_t errlen);

/* Write ls to path atomically (temporary file in the same folder, then rename): a failure
 * leaves no partial file. Returns 0, the codes of eigcal_lineset_format, or the -errno of
 * the write (eigcal_atomic_write_buffer), with err filled. */
int eigcal_lineset_write(const char *path, const struct eigcal_lineset *ls, char *err,
                         size_t errlen);

#endif
