/*
 * host/util/atomic.h: write a file so that readers see either the old file or the whole new one.
 *
 * The new content goes to a unique temporary file in the target's directory ("PATH.tmpXXXXXX",
 * so the final rename never crosses a file system); commit flushes it to disk and renames it
 * over PATH; abort (or any failure) removes it. A crash or an error never leaves a partial
 * PATH behind.
 *
 *   char tmp[4096];
 *   FILE *f = eigcal_atomic_open("out/calib.json", tmp, sizeof tmp);
 *   if (f == NULL) return -errno;
 *   if (fputs(text, f) == EOF) { eigcal_atomic_abort(f, tmp); return -EIO; }
 *   int rc = eigcal_atomic_commit(f, tmp, "out/calib.json");   (0 or -errno)
 *
 * Error codes: the convention of host/util/errors.h (0 or -errno, messages in err).
 *
 * PATH "-" (EIGCAL_ATOMIC_STDOUT) is standard output: the content is held in an anonymous
 * temporary file (tmpfile) and copied to stdout by commit, so a failure before commit writes
 * nothing there; tmp_path is set to "". Tools whose output is not text refuse "-" first.
 * A PATH that exists and is neither a regular file nor a directory (/dev/null, a FIFO, a
 * device) is handled the same way and written in place at commit: a rename would replace the
 * device node itself (as root, /dev/null would become a regular file).
 *
 * Host only (POSIX). Not safe against another process writing the same PATH at the same time
 * (the last rename wins, which is still a whole file).
 */
#ifndef EIGCAL_HOST_ATOMIC_H
#define EIGCAL_HOST_ATOMIC_H

#include <stddef.h>
#include <stdio.h>

#define EIGCAL_ATOMIC_STDOUT "-" /* the path that means standard output */

/* Create the temporary file for PATH, opened for writing ("w" semantics, binary), with the
 * permissions a plain fopen would give (0666 minus the umask). Its name is stored in
 * tmp_path (tmp_len bytes, NUL-terminated; strlen(path) + 8 bytes are enough). Returns the
 * stream, or NULL with errno set (ENAMETOOLONG when tmp_path is too small). */
FILE *eigcal_atomic_open(const char *path, char *tmp_path, size_t tmp_len);

/* Flush, fsync and close f, then rename tmp_path to path (and fsync the directory, best
 * effort). Returns 0, or -errno of the first step that failed; on failure the temporary
 * file is removed and path is untouched. f is closed in every case. */
int eigcal_atomic_commit(FILE *f, const char *tmp_path, const char *path);

/* Close f (may be NULL) and remove tmp_path. Never fails; errno is preserved so the caller
 * can still report the error that made it abort. */
void eigcal_atomic_abort(FILE *f, const char *tmp_path);

/* Write len bytes of data to path atomically (eigcal_atomic_open, fwrite, commit). Returns
 * 0, or -errno of the failed step (-EIO when none is known) with err filled ("cannot create
 * PATH: ...", "cannot write PATH: ..."); a failure
 * leaves no file and no temporary behind. */
int eigcal_atomic_write_buffer(const char *path, const void *data, size_t len, char *err, size_t errlen);

/* The printf format check of GCC and Clang on a function's format argument f and its first
 * variable argument a (nothing elsewhere). */
#if defined(__GNUC__)
#define EIGCAL_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define EIGCAL_PRINTF(f, a)
#endif

/* printf into the caller's message buffer err (errlen bytes, cut to fit): the err/errlen
 * convention of the host functions. Does nothing when err is NULL or errlen is 0. */
void eigcal_set_err(char *err, size_t errlen, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* The message of bad input into err, "NAME:LINE: MSG" (or "NAME: MSG" when line <= 0, MSG
 * printf-style, cut at 400 bytes), and -EINVAL: the readers' `return bad(...)`. */
int eigcal_err_input(char *err, size_t errlen, const char *name, int line, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

/* Whole-file reads are capped: a reader given /dev/zero or a file of gigabytes must say so
 * instead of eating the machine's memory. Each format has its own limit (lines_io.h,
 * calib_io.h); this is the default of eigcal_file_read_all. */
#define EIGCAL_FILE_MAX_BYTES ((size_t)1 << 30) /* 1 GiB */

/* The whole file at path in a malloc'ed buffer (*out, *outlen; free with free()) with a NUL
 * after the last byte (not counted in *outlen). path must be a regular file or a pipe (a
 * FIFO, /dev/stdin from a pipe, a shell's <(...)) of at most max bytes: a regular file is
 * measured before anything is read; a pipe is read up to max bytes and refused if more
 * follow. Returns 0, or the -errno of eigcal_file_read_all below (-EINVAL when path, out
 * or outlen is NULL) with err filled, naming the path and `what` (e.g. "lines
 * file"): "cannot open PATH: REASON", "PATH is a directory, not a WHAT", "PATH is a device,
 * not a WHAT", "PATH is N bytes, more than the limit of M bytes for a WHAT", "PATH: out of
 * memory ...", "cannot read PATH: REASON". *out is NULL on failure. */
int eigcal_file_read_max(const char *path, size_t max, const char *what, char **out,
                         size_t *outlen, char *err, size_t errlen);

/* A parser of a whole file's text (len bytes, NUL after them; name for its messages) into
 * *out: 0 or an error code with err filled. */
typedef int (*eigcal_file_parser)(const char *text, size_t len, const char *name, void *out,
                                  char *err, size_t errlen);

/* Read path as eigcal_file_read_max does and parse its text with path as the name; the
 * buffer is freed. Returns the read's code (err filled, parse not called) or parse's. */
int eigcal_file_parse_max(const char *path, size_t max, const char *what,
                          eigcal_file_parser parse, void *out, char *err, size_t errlen);

/* The same with max = EIGCAL_FILE_MAX_BYTES and the reason as -errno: -EISDIR, -ENODEV (a
 * device), -EFBIG (over the limit), -ENOMEM, or the -errno of open/read. */
int eigcal_file_read_all(const char *path, char **out, size_t *outlen);

#endif
