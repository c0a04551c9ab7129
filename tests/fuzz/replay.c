/* Replay of fuzz inputs without libFuzzer: feeds every file named on the command line (or
 * found in a folder named there) to the harness's LLVMFuzzerTestOneInput once. Built with
 * ASan and UBSan for `make test` (tests/e2e/fuzz_replay.sh), so the committed corpus,
 * including the inputs that once failed, is checked on every run without clang's libFuzzer.
 * Exit 0 when every input ran (a sanitizer or the harness aborts the process otherwise). */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "host/util/atomic.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int run_file(const char *path)
{
    char *buf = NULL;
    size_t len = 0;
    int rc = eigcal_file_read_all(path, &buf, &len);
    if (rc != 0) {
        fprintf(stderr, "fuzz replay: error: cannot read %s: %s\n", path, strerror(-rc));
        return -1;
    }
    (void)LLVMFuzzerTestOneInput((const uint8_t *)buf, len);
    free(buf);
    return 0;
}

static int cmp_names(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* The regular files of a folder, in name order (so runs are reproducible). */
static int run_dir(const char *dir, int *count)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    char **names = NULL, path[4096];
    size_t n = 0, cap = 0, i;
    int rc = 0;

    if (d == NULL) {
        fprintf(stderr, "fuzz replay: error: cannot open %s\n", dir);
        return -1;
    }
    while ((e = readdir(d)) != NULL) {
        char **q;
        if (e->d_name[0] == '.')
            continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 64;
            q = realloc(names, cap * sizeof *q);
            if (q == NULL) {
                rc = -1;
                break;
            }
            names = q;
        }
        names[n] = strdup(e->d_name);
        if (names[n] == NULL) {
            rc = -1;
            break;
        }
        n++;
    }
    closedir(d);
    if (rc == 0)
        qsort(names, n, sizeof *names, cmp_names);
    for (i = 0; i < n; i++) {
        struct stat sb;
        if (rc == 0) {
            snprintf(path, sizeof path, "%s/%s", dir, names[i]);
            if (stat(path, &sb) == 0 && S_ISREG(sb.st_mode)) {
                rc = run_file(path);
                ++*count;
            }
        }
        free(names[i]);
    }
    free(names);
    return rc;
}

int main(int argc, char **argv)
{
    int i, count = 0;

    for (i = 1; i < argc; i++) {
        struct stat sb;
        if (stat(argv[i], &sb) != 0) {
            fprintf(stderr, "fuzz replay: error: %s does not exist\n", argv[i]);
            return 1;
        }
        if (S_ISDIR(sb.st_mode) ? run_dir(argv[i], &count) != 0 : run_file(argv[i]) != 0)
            return 1;
        if (!S_ISDIR(sb.st_mode))
            count++;
    }
    printf("fuzz replay: %d inputs\n", count);
    return 0;
}
