/*
 * host/io/session.h: the session folder (README.md, "File formats").
 *
 * A session folder holds session.txt and the PNG frames it names:
 *
 *   eigcal-session 1
 *   image 640 480
 *   frame position=0 pattern=white file=p000_white.png
 *   frame position=0 pattern=black file=p000_black.png
 *   frame position=0 pattern=stripes angle=0 file=p000_a000.png
 *   frame position=0 pattern=stripes angle=90 file=p000_a090.png
 *
 * Reading:
 *
 *   struct eigcal_session s;
 *   char err[4200];
 *   if (eigcal_session_read("capture1", &s, err, sizeof err) != 0) { puts(err); return 1; }
 *   for (int i = 0; i < s.nframes; i++)
 *       if (s.frames[i].pattern == EIGCAL_PATTERN_STRIPES)
 *           ... s.dir "/" s.frames[i].file, angle s.frames[i].angle ...
 *   eigcal_session_free(&s);
 *
 * Writing:
 *
 *   struct eigcal_session s;
 *   eigcal_session_init(&s, 640, 480);
 *   eigcal_session_add(&s, 0, EIGCAL_PATTERN_WHITE, 0.0, "p000_white.png");
 *   eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, 45.0, "p000_a045.png");
 *   eigcal_session_write("capture1", &s, err, sizeof err);
 *   eigcal_session_free(&s);
 *
 * Frame file names follow the convention pPPP_white.png, pPPP_black.png, pPPP_aAAA.png
 * (position and angle in degrees, zero-padded to 3 digits); readers must not rely on it.
 *
 * All functions returning int give 0 on success and a negative errno on failure
 * (host/util/errors.h): -EINVAL for a malformed session file or a bad argument, -ENOMEM, or
 * what the system said (-ENOENT for a missing session.txt or frame file, the -errno of the
 * atomic write); err (if not NULL and errlen > 0) then holds a message. A struct eigcal_session that was zeroed, initialised,
 * read or freed may be freed (again).
 */
#ifndef EIGCAL_HOST_SESSION_H
#define EIGCAL_HOST_SESSION_H

#include <stddef.h>

#define EIGCAL_SESSION_FILE "session.txt"
#define EIGCAL_SESSION_VERSION 1
/* Limits of the reader: session.txt of at most 1 MiB (a session of 1000 positions with 10
 * frames each is about 70 kB) and at most 10000 frames (the check that no file is named
 * twice compares every pair). */
#define EIGCAL_SESSION_MAX_BYTES (1024 * 1024)
#define EIGCAL_SESSION_MAX_FRAMES 10000

/* The pattern a frame shows. OTHER is any pattern=NAME this version does not know: the
 * token is kept verbatim in extra (and written back from there). */
enum {
    EIGCAL_PATTERN_WHITE = 0,
    EIGCAL_PATTERN_BLACK = 1,
    EIGCAL_PATTERN_STRIPES = 2,
    EIGCAL_PATTERN_OTHER = 3
};

struct eigcal_session_frame {
    int position;   /* >= 0: frames of one position were taken without moving the camera */
    int pattern;    /* EIGCAL_PATTERN_* */
    double angle;   /* degrees, direction of the stripes on the screen; 0 unless stripes */
    char file[256]; /* path relative to the session folder, never escaping it */
    char extra[256]; /* unknown key=value tokens, space-separated, in file order, kept
                        (an angle= on a frame that is not stripes is kept here, last) */
};

struct eigcal_session {
    int width, height; /* the "image W H" line, px */
    int nframes, cap;  /* frames in use / allocated */
    struct eigcal_session_frame *frames; /* owned */
    char dir[4096];    /* the folder it was read from (as given), "" if built in memory */
};

/* An empty session (no frames, dir "") of the given image size. Allocates nothing. */
void eigcal_session_init(struct eigcal_session *s, int width, int height);

/* Read DIR/session.txt into s (overwritten, not freed first) and check it against the
 * folder. Errors read "DIR/session.txt:LINE: what" for: a missing or wrong first line
 * (must be "eigcal-session 1"), a missing or malformed "image W H" line, an unknown line
 * keyword, a token that is not key=value, a repeated key, a bad position, a missing
 * pattern, a stripes frame without angle, a non-finite angle, a missing file= token, a file
 * path that is absolute or contains a ".." component (escapes the folder), a file that does
 * not exist or is not a regular file (the message names it), a file that is a symbolic link
 * or lies in a linked folder whose target is outside the folder (links that stay inside are
 * followed), a file named twice (with the line of the first), more than
 * EIGCAL_SESSION_MAX_FRAMES frames, a session without frames, and a session without any
 * stripes frame. session.txt must be a regular file of at most EIGCAL_SESSION_MAX_BYTES.
 * A missing session.txt gives "DIR/session.txt: cannot open: REASON". On failure s is left
 * empty. '#' starts a comment anywhere on a line; blank lines are skipped. */
int eigcal_session_read(const char *dir, struct eigcal_session *s, char *err, size_t errlen);
/* eigcal_session_read for a session still being captured (eigcal-capture --resume): the
 * same checks, except that a session without frames or without any stripes frame (a
 * capture stopped during its first position) is accepted. */
int eigcal_session_read_partial(const char *dir, struct eigcal_session *s, char *err,
                                size_t errlen);

/* Append a frame. angle is stored only for EIGCAL_PATTERN_STRIPES (0 otherwise). file must
 * be a non-empty relative path shorter than 256 bytes without whitespace. 0, -EINVAL for
 * bad arguments (bad position or pattern, non-finite angle, bad file) or -ENOMEM. */
int eigcal_session_add(struct eigcal_session *s, int position, int pattern, double angle,
                       const char *file);

/* Write s as DIR/session.txt (atomic: temporary file in DIR, fsync, rename). The folder
 * must exist. Frames are written in order; angles with the fewest digits that read back
 * exactly. Does not check that the frame files exist. */
int eigcal_session_write(const char *dir, const struct eigcal_session *s, char *err,
                         size_t errlen);

/* The distinct positions of s in ascending order: the first min(count, max) are stored in
 * positions (which may be NULL when max is 0). Returns the total count. */
int eigcal_session_positions(const struct eigcal_session *s, int *positions, int max);

/* "white", "black", "stripes", or "other". */
const char *eigcal_session_pattern_name(int pattern);

/* Release the frames and reset s to an empty session of size 0 x 0. NULL is fine. */
void eigcal_session_free(struct eigcal_session *s);

#endif
