/*
 * Temporary folders and small file helpers for the CMocka suites. They fail the running test
 * (cmocka assertions) when the file system does not do what they ask.
 *
 *   char dir[512];
 *   tu_make_tmpdir(dir, sizeof dir, "calib");    ($TMPDIR or /tmp)/eigcal-calib-XXXXXX
 *   ... write files into dir ...
 *   tu_remove_tmpdir(dir);                       its files, then the folder (asserted)
 *
 * Header-only (static inline): the helpers call cmocka, and the .c files of tests/support
 * are also linked into the bench programs, which do not link cmocka.
 */
#ifndef EIGCAL_TU_TMPDIR_H
#define EIGCAL_TU_TMPDIR_H

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "fsutil.h" /* tu_remove_tree */

/* tests/data/FILE, relative to the repository root where `make test` runs; the folder
 * EIGCAL_TEST_DATA names overrides tests/data. */
static inline void tu_data_path(char *out, size_t n, const char *file)
{
    const char *dir = getenv("EIGCAL_TEST_DATA");
    snprintf(out, n, "%s/%s", dir != NULL ? dir : "tests/data", file);
}

/* A fresh folder ($TMPDIR or /tmp)/eigcal-TAG-XXXXXX, its name in dir (n bytes). */
static inline void tu_make_tmpdir(char *dir, size_t n, const char *tag)
{
    const char *base = getenv("TMPDIR");
    snprintf(dir, n, "%s/eigcal-%s-XXXXXX", base != NULL ? base : "/tmp", tag);
    assert_non_null(mkdtemp(dir));
}

/* Remove the files of a flat folder, then the folder; the folder must open and go away. */
static inline void tu_remove_tmpdir(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    char p[4096];

    assert_non_null(d);
    while ((e = readdir(d)) != NULL) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        unlink(p);
    }
    closedir(d);
    assert_int_equal(rmdir(dir), 0);
}

/* The number of entries of a folder besides "." and "..". */
static inline int tu_count_entries(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    int n = 0;

    assert_non_null(d);
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0)
            n++;
    closedir(d);
    return n;
}

/* The whole file, NUL-terminated, in a malloc'ed buffer (free it); its length in *len
 * unless len is NULL. */
static inline char *tu_slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    char *buf;
    long n;

    assert_non_null(f);
    assert_int_equal(fseek(f, 0, SEEK_END), 0);
    n = ftell(f);
    assert_true(n >= 0);
    rewind(f);
    buf = malloc((size_t)n + 1);
    assert_non_null(buf);
    assert_int_equal(fread(buf, 1, (size_t)n, f), (size_t)n);
    buf[n] = '\0';
    fclose(f);
    if (len != NULL)
        *len = (size_t)n;
    return buf;
}

/* Write n bytes of data as the whole file path (created or truncated); asserted. */
static inline void tu_write_file(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "wb");

    assert_non_null(f);
    assert_int_equal(fwrite(data, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
}

#endif
