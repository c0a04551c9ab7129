#include "host/io/lines_io.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/util/atomic.h"

static const char ws[] = " \t\r\v\f";

/* The core indexes points as xy[2 * i] with int i, so the point count must stay below this. */
#define MAX_POINTS (INT_MAX / 2 - 1)

/* Make room for `need` elements of `size` bytes, growing by doubling so that appending n
 * items costs O(n) in total. Returns 0 or -ENOMEM (the old block is kept then). */
static int grow(void **p, size_t *cap, size_t need, size_t size)
{
    size_t ncap;
    void *q;

    if (need <= *cap)
        return 0;
    ncap = *cap < 16 ? 16 : *cap;
    while (ncap < need) {
        if (ncap > SIZE_MAX / 2)
            return -ENOMEM;
        ncap *= 2;
    }
    if (ncap > SIZE_MAX / size)
        return -ENOMEM;
    q = realloc(*p, ncap * size);
    if (q == NULL)
        return -ENOMEM;
    *p = q;
    *cap = ncap;
    return 0;
}

static uint32_t hash_u32(uint32_t x)
{
    /* A multiply-xorshift mix: consecutive IDs, the common case, spread over the table. */
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

static uint32_t hash_pair(int a, int b)
{
    int lo = a < b ? a : b, hi = a < b ? b : a;
    return hash_u32((uint32_t)lo * 0x9e3779b1u ^ hash_u32((uint32_t)hi));
}

void eigcal_lineset_init(struct eigcal_lineset *ls, int width, int height)
{
    memset(ls, 0, sizeof *ls);
    ls->width = width;
    ls->height = height;
}

void eigcal_lineset_free(struct eigcal_lineset *ls)
{
    int g;

    if (ls == NULL)
        return;
    if (ls->group_attrs != NULL)
        for (g = 0; g < ls->ngroups; g++)
            free(ls->group_attrs[g]);
    free(ls->xy);
    free(ls->line_start);
    free(ls->line_group);
    free(ls->ortho);
    free(ls->group_id);
    free(ls->group_attrs);
    free(ls->group_hash);
    free(ls->ortho_hash);
    eigcal_lineset_init(ls, 0, 0);
}

int eigcal_lineset_group_index(const struct eigcal_lineset *ls, int id)
{
    size_t mask, i;
    int slot;

    if (ls->group_hash_cap == 0 || id < 0)
        return -ENOENT;
    mask = ls->group_hash_cap - 1;
    for (i = hash_u32((uint32_t)id) & mask;; i = (i + 1) & mask) {
        slot = ls->group_hash[i];
        if (slot == 0)
            return -ENOENT;
        if (ls->group_id[slot - 1] == id)
            return slot - 1;
    }
}

/* The hash of entry k of the group table (its ID) or of the ortho table (its pair). */
static uint32_t group_key(const struct eigcal_lineset *ls, int k)
{
    return hash_u32((uint32_t)ls->group_id[k]);
}

static uint32_t ortho_key(const struct eigcal_lineset *ls, int k)
{
    return hash_pair(ls->ortho[2 * k], ls->ortho[2 * k + 1]);
}

/* Rebuild an open-addressing table (*tab of *cap slots holding entry index + 1, 0 empty)
 * of the n entries at twice the size once it would be half full with count entries (so
 * probes stay short). 0 or -ENOMEM (the old table kept). */
static int hash_reserve(const struct eigcal_lineset *ls, int **tab, size_t *cap, int n,
                        size_t count, uint32_t (*key)(const struct eigcal_lineset *, int))
{
    size_t ncap, mask, i;
    int k, *t;

    if (count * 2 <= *cap)
        return 0;
    ncap = *cap < 32 ? 32 : *cap;
    while (count * 2 > ncap)
        ncap *= 2;
    t = calloc(ncap, sizeof *t);
    if (t == NULL)
        return -ENOMEM;
    mask = ncap - 1;
    for (k = 0; k < n; k++) {
        for (i = key(ls, k) & mask; t[i] != 0; i = (i + 1) & mask)
            ;
        t[i] = k + 1;
    }
    free(*tab);
    *tab = t;
    *cap = ncap;
    return 0;
}

static int attrs_ok(const char *attrs)
{
    return strpbrk(attrs, "\n\r#") == NULL;
}

int eigcal_lineset_group_position(const struct eigcal_lineset *ls, int g)
{
    const char *s;
    if (ls == NULL || g < 0 || g >= ls->ngroups || ls->group_attrs == NULL ||
        ls->group_attrs[g] == NULL)
        return -1;
    for (s = ls->group_attrs[g]; *s != '\0';) {
        while (*s == ' ' || *s == '\t') s++;
        if (strncmp(s, "position=", 9) == 0) {
            char *end;
            long v;
            if (s[9] < '0' || s[9] > '9') return -1; /* no sign, no space */
            errno = 0;
            v = strtol(s + 9, &end, 10);
            if (errno == 0 && (*end == '\0' || *end == ' ' || *end == '\t') && v <= 1000000000L)
                return (int)v;
            return -1;
        }
        while (*s != '\0' && *s != ' ' && *s != '\t') s++;
    }
    return -1;
}

int eigcal_lineset_add_group(struct eigcal_lineset *ls, int id, const char *attrs)
{
    size_t n, mask, i, cap, alen;
    char *copy;
    int g;

    if (attrs == NULL)
        attrs = "";
    if (id < 0 || !attrs_ok(attrs))
        return -EINVAL;
    if (ls->ngroups >= INT_MAX - 1)
        return -ENOMEM;
    if (eigcal_lineset_group_index(ls, id) >= 0)
        return -EEXIST;
    n = (size_t)ls->ngroups + 1;
    cap = ls->cap_groups;
    if (grow((void **)&ls->group_id, &cap, n, sizeof *ls->group_id) != 0)
        return -ENOMEM;
    if (cap != ls->cap_groups) {
        /* group_attrs shares cap_groups, which only moves once both arrays hold it. */
        char **q = realloc(ls->group_attrs, cap * sizeof *q);
        if (q == NULL)
            return -ENOMEM;
        ls->group_attrs = q;
        ls->cap_groups = cap;
    }
    if (hash_reserve(ls, &ls->group_hash, &ls->group_hash_cap, ls->ngroups, n, group_key) != 0)
        return -ENOMEM;
    /* Stored trimmed, as the reader would give it back after a write. */
    attrs += strspn(attrs, ws);
    alen = strlen(attrs);
    while (alen > 0 && strchr(ws, attrs[alen - 1]) != NULL)
        alen--;
    copy = malloc(alen + 1);
    if (copy == NULL)
        return -ENOMEM;
    memcpy(copy, attrs, alen);
    copy[alen] = '\0';
    g = ls->ngroups;
    ls->group_id[g] = id;
    ls->group_attrs[g] = copy;
    mask = ls->group_hash_cap - 1;
    for (i = hash_u32((uint32_t)id) & mask; ls->group_hash[i] != 0; i = (i + 1) & mask)
        ;
    ls->group_hash[i] = g + 1;
    ls->ngroups = g + 1;
    return g;
}

static int ortho_find(const struct eigcal_lineset *ls, int a, int b)
{
    size_t mask, i;
    int slot, x, y;

    if (ls->ortho_hash_cap == 0)
        return -ENOENT;
    mask = ls->ortho_hash_cap - 1;
    for (i = hash_pair(a, b) & mask;; i = (i + 1) & mask) {
        slot = ls->ortho_hash[i];
        if (slot == 0)
            return -ENOENT;
        x = ls->ortho[2 * (slot - 1)];
        y = ls->ortho[2 * (slot - 1) + 1];
        if ((x == a && y == b) || (x == b && y == a))
            return slot - 1;
    }
}

int eigcal_lineset_add_ortho(struct eigcal_lineset *ls, int a, int b)
{
    size_t n, mask, i;
    int p;

    if (a < 0 || b < 0 || a >= ls->ngroups || b >= ls->ngroups || a == b)
        return -EINVAL;
    if (ortho_find(ls, a, b) >= 0)
        return -EEXIST;
    if (ls->northo >= INT_MAX / 2 - 1)
        return -ENOMEM;
    n = (size_t)ls->northo + 1;
    if (grow((void **)&ls->ortho, &ls->cap_ortho, 2 * n, sizeof *ls->ortho) != 0)
        return -ENOMEM;
    if (hash_reserve(ls, &ls->ortho_hash, &ls->ortho_hash_cap, ls->northo, n, ortho_key) != 0)
        return -ENOMEM;
    p = ls->northo;
    ls->ortho[2 * p] = a;
    ls->ortho[2 * p + 1] = b;
    mask = ls->ortho_hash_cap - 1;
    for (i = hash_pair(a, b) & mask; ls->ortho_hash[i] != 0; i = (i + 1) & mask)
        ;
    ls->ortho_hash[i] = p + 1;
    ls->northo = p + 1;
    return 0;
}

/* Lines are built in three steps so the reader can stream point rows straight into xy:
 * line_begin reserves the line's slot, push_point appends, line_end closes it. Between
 * lines, line_start[nlines] == npoints. */
static int line_begin(struct eigcal_lineset *ls, int group)
{
    size_t need = (size_t)ls->nlines + 2; /* the line's start and the end offset after it */
    size_t cap = ls->cap_lines;

    if (ls->nlines >= INT_MAX - 2)
        return -ENOMEM;
    if (grow((void **)&ls->line_start, &cap, need, sizeof *ls->line_start) != 0)
        return -ENOMEM;
    if (cap != ls->cap_lines) {
        int *q = realloc(ls->line_group, cap * sizeof *q);
        if (q == NULL)
            return -ENOMEM; /* cap_lines stays at what both arrays hold */
        ls->line_group = q;
        ls->cap_lines = cap;
    }
    if (ls->nlines == 0)
        ls->line_start[0] = 0;
    ls->line_group[ls->nlines] = group;
    return 0;
}

static int push_point(struct eigcal_lineset *ls, double x, double y)
{
    size_t n = (size_t)ls->npoints + 1;

    if (ls->npoints >= MAX_POINTS)
        return -ENOMEM;
    if (grow((void **)&ls->xy, &ls->cap_points, 2 * n, sizeof *ls->xy) != 0)
        return -ENOMEM;
    ls->xy[2 * ls->npoints] = x;
    ls->xy[2 * ls->npoints + 1] = y;
    ls->npoints++;
    return 0;
}

static void line_end(struct eigcal_lineset *ls)
{
    ls->nlines++;
    ls->line_start[ls->nlines] = ls->npoints;
}

int eigcal_lineset_add_line(struct eigcal_lineset *ls, int group, int n, const double *xy)
{
    int i, rc, start = ls->npoints;

    if (xy == NULL || n < EIGCAL_LINES_MIN_POINTS || group < -1 || group >= ls->ngroups)
        return -EINVAL;
    for (i = 0; i < 2 * n; i++)
        if (!isfinite(xy[i]))
            return -EDOM;
    if (n > MAX_POINTS - ls->npoints)
        return -ENOMEM;
    rc = line_begin(ls, group);
    if (rc != 0)
        return rc;
    for (i = 0; i < n; i++) {
        rc = push_point(ls, xy[2 * i], xy[2 * i + 1]);
        if (rc != 0) {
            ls->npoints = start; /* drop the partial line */
            return rc;
        }
    }
    line_end(ls);
    return ls->nlines - 1;
}

static size_t table_cap(size_t count)
{
    size_t cap = 32;
    while (count * 2 > cap)
        cap *= 2;
    return cap;
}

int eigcal_lineset_prune_groups(struct eigcal_lineset *ls, int min_lines)
{
    int *count, *map, *gtab, *otab, g, k, p, kept = 0, removed, np = 0;
    size_t gcap, ocap, mask, i;

    if (ls->ngroups == 0)
        return 0;
    /* Everything that allocates comes first, so a failure leaves ls as it was. */
    gcap = table_cap((size_t)ls->ngroups);
    ocap = table_cap((size_t)ls->northo);
    count = calloc((size_t)ls->ngroups, sizeof *count);
    map = malloc((size_t)ls->ngroups * sizeof *map);
    gtab = calloc(gcap, sizeof *gtab);
    otab = calloc(ocap, sizeof *otab);
    if (count == NULL || map == NULL || gtab == NULL || otab == NULL) {
        free(count);
        free(map);
        free(gtab);
        free(otab);
        return -ENOMEM;
    }
    for (k = 0; k < ls->nlines; k++)
        if (ls->line_group[k] >= 0)
            count[ls->line_group[k]]++;
    for (g = 0; g < ls->ngroups; g++) {
        if (count[g] >= min_lines) {
            map[g] = kept;
            ls->group_id[kept] = ls->group_id[g];
            ls->group_attrs[kept] = ls->group_attrs[g];
            kept++;
        } else {
            map[g] = -1;
            free(ls->group_attrs[g]);
        }
    }
    removed = ls->ngroups - kept;
    for (k = 0; k < ls->nlines; k++)
        if (ls->line_group[k] >= 0)
            ls->line_group[k] = map[ls->line_group[k]];
    for (p = 0; p < ls->northo; p++) {
        int a = map[ls->ortho[2 * p]], b = map[ls->ortho[2 * p + 1]];
        if (a >= 0 && b >= 0) {
            ls->ortho[2 * np] = a;
            ls->ortho[2 * np + 1] = b;
            np++;
        }
    }
    ls->ngroups = kept;
    ls->northo = np;
    /* The lookup tables held the old indices: refill the new ones. */
    mask = gcap - 1;
    for (g = 0; g < kept; g++) {
        for (i = hash_u32((uint32_t)ls->group_id[g]) & mask; gtab[i] != 0; i = (i + 1) & mask)
            ;
        gtab[i] = g + 1;
    }
    mask = ocap - 1;
    for (p = 0; p < np; p++) {
        for (i = hash_pair(ls->ortho[2 * p], ls->ortho[2 * p + 1]) & mask; otab[i] != 0;
             i = (i + 1) & mask)
            ;
        otab[i] = p + 1;
    }
    free(ls->group_hash);
    free(ls->ortho_hash);
    ls->group_hash = gtab;
    ls->ortho_hash = otab;
    ls->group_hash_cap = gcap;
    ls->ortho_hash_cap = ocap;
    free(count);
    free(map);
    return removed;
}

struct eigcal_lines eigcal_lineset_view(const struct eigcal_lineset *ls)
{
    static const int zero_start[1] = {0};
    struct eigcal_lines L;

    L.xy = ls->xy;
    L.line_start = ls->line_start != NULL ? ls->line_start : zero_start;
    L.line_group = ls->line_group;
    L.ortho = ls->ortho;
    L.nlines = ls->nlines;
    L.ngroups = ls->ngroups;
    L.northo = ls->northo;
    /* (Unweighted. These were once left unset: on x86-64 the stack happened to hold zeros,
     * the aarch64 build under qemu read garbage weights and crashed.) */
    L.line_weight = NULL;
    L.ortho_weight = NULL;
    return L;
}

/* ---- reader ---- */

struct parser {
    const char *name;
    int lineno;
    char *err;
    size_t errlen;
};

/* The next whitespace-separated token of *p, NUL-terminated in place, or NULL at the end.
 * *p moves past the token (and past the NUL written after it). */
static char *next_token(char **p)
{
    char *s = *p + strspn(*p, ws), *e;

    if (*s == '\0') {
        *p = s;
        return NULL;
    }
    e = s + strcspn(s, ws);
    if (*e != '\0')
        *e++ = '\0';
    *p = e;
    return s;
}

/* "NAME:LINE: MSG" (or "NAME: MSG" before the first line) into the parser's err; -EINVAL. */
#define perr(ps, ...) eigcal_err_input((ps)->err, (ps)->errlen, (ps)->name, (ps)->lineno, __VA_ARGS__)

/* An int token: decimal, the whole token, in range. what names it in the message. */
static int parse_int(struct parser *ps, const char *tok, const char *what, int *out)
{
    char *end;
    long v;

    if (tok == NULL)
        return perr(ps, "missing %s", what);
    errno = 0;
    v = strtol(tok, &end, 10);
    if (end == tok || *end != '\0')
        return perr(ps, "bad %s `%s`: expected an integer", what, tok);
    if (errno == ERANGE || v > INT_MAX || v < INT_MIN)
        return perr(ps, "%s `%s` is out of range", what, tok);
    *out = (int)v;
    return 0;
}

/* A coordinate token: a finite decimal number filling the whole token. strtod reports
 * overflow (1e400) as ERANGE with +-HUGE_VAL; underflow to a tiny or zero value is a
 * harmless loss of digits and is accepted. */
static int parse_coord(struct parser *ps, const char *tok, double *out)
{
    char *end;
    double v;

    errno = 0;
    v = strtod(tok, &end);
    if (end == tok || *end != '\0')
        return perr(ps, "bad number `%s`: expected a decimal coordinate (x y per row)", tok);
    if (errno == ERANGE && fabs(v) == HUGE_VAL)
        return perr(ps, "number `%s` is out of range (overflow): coordinates are pixels", tok);
    if (!isfinite(v))
        return perr(ps, "coordinate `%s` is not finite: remove the point or its line", tok);
    *out = v;
    return 0;
}

static int is_keyword(const char *tok)
{
    return strcmp(tok, "eigcal-lines") == 0 || strcmp(tok, "image") == 0 ||
           strcmp(tok, "group") == 0 || strcmp(tok, "ortho") == 0 || strcmp(tok, "line") == 0;
}

/* Does tok start like a number (so a stray point row is not called an unknown keyword)? */
static int looks_numeric(const char *tok)
{
    char *end;
    (void)strtod(tok, &end);
    return end != tok;
}

static char *trim(char *s)
{
    char *e;

    s += strspn(s, ws);
    e = s + strlen(s);
    while (e > s && strchr(ws, e[-1]) != NULL)
        *--e = '\0';
    return s;
}

static int no_more(struct parser *ps, char **p, const char *record)
{
    char *extra = next_token(p);
    if (extra != NULL)
        return perr(ps, "unexpected `%s` after %s: the record ends there", extra, record);
    return 0;
}

static int parse_body(struct parser *ps, const char *text, size_t len, struct eigcal_lineset *ls)
{
    char *buf = NULL, *p, *tok;
    size_t bufcap = 0, pos = 0, n;
    int have_header = 0, have_image = 0;
    int remaining = 0;     /* point rows the current line still needs */
    int line_lineno = 0;   /* where the current (or last) `line` record is */
    int line_declared = 0; /* N of that record */
    int line_gid = 0;      /* G of that record */
    int after_points = 0;  /* the last record was the last point row of a line */
    int rc = -EINVAL;

    while (pos < len || remaining > 0) {
        const char *eol;
        double x, y;

        if (pos >= len) {
            ps->lineno = line_lineno;
            perr(ps, "`line %d %d` announces %d points but only %d follow before the end of the "
                     "file: fix the count or add the missing rows",
                 line_gid, line_declared, line_declared, line_declared - remaining);
            goto out;
        }
        eol = memchr(text + pos, '\n', len - pos);
        n = eol != NULL ? (size_t)(eol - (text + pos)) : len - pos;
        ps->lineno++;
        if (ps->lineno == INT_MAX) {
            perr(ps, "too many lines in the file");
            goto out;
        }
        if (memchr(text + pos, '\0', n) != NULL) {
            perr(ps, "contains a NUL byte: this is not a text lines file");
            goto out;
        }
        if (grow((void **)&buf, &bufcap, n + 1, 1) != 0) {
            perr(ps, "out of memory");
            rc = -ENOMEM;
            goto out;
        }
        memcpy(buf, text + pos, n);
        buf[n] = '\0';
        pos += n + (eol != NULL ? 1 : 0);
        p = strchr(buf, '#');
        if (p != NULL)
            *p = '\0';
        p = buf;
        tok = next_token(&p);
        if (tok == NULL)
            continue; /* blank or comment only */

        if (!have_header) {
            int version;
            if (strcmp(tok, "eigcal-lines") != 0) {
                perr(ps, "expected the header `eigcal-lines %d` as the first record, found `%s`: "
                         "is this a lines file?",
                     EIGCAL_LINES_VERSION, tok);
                goto out;
            }
            tok = next_token(&p);
            if (tok == NULL) {
                perr(ps, "the header has no version: write `eigcal-lines %d`",
                     EIGCAL_LINES_VERSION);
                goto out;
            }
            if (parse_int(ps, tok, "header version", &version) != 0)
                goto out;
            if (version > EIGCAL_LINES_VERSION) {
                perr(ps, "lines format version %d is newer than this eigcal reads (%d): update "
                         "eigcal to read it",
                     version, EIGCAL_LINES_VERSION);
                goto out;
            }
            if (version < 1) {
                perr(ps, "bad header version %d: write `eigcal-lines %d`", version,
                     EIGCAL_LINES_VERSION);
                goto out;
            }
            if (no_more(ps, &p, "the header") != 0)
                goto out;
            have_header = 1;
            continue;
        }

        if (remaining > 0) {
            if (is_keyword(tok)) {
                int lno = ps->lineno;
                ps->lineno = line_lineno;
                perr(ps, "`line %d %d` announces %d points but only %d follow (the next record, "
                         "`%s`, is at line %d): fix the count or add the missing rows",
                     line_gid, line_declared, line_declared, line_declared - remaining, tok, lno);
                goto out;
            }
            if (parse_coord(ps, tok, &x) != 0)
                goto out;
            tok = next_token(&p);
            if (tok == NULL) {
                perr(ps, "point row has one number: expected `x y`");
                goto out;
            }
            if (parse_coord(ps, tok, &y) != 0)
                goto out;
            if (no_more(ps, &p, "the point `x y`") != 0)
                goto out;
            if (push_point(ls, x, y) != 0) {
                perr(ps, "too many points (out of memory)");
                rc = -ENOMEM;
                goto out;
            }
            if (--remaining == 0) {
                line_end(ls);
                after_points = 1;
            }
            continue;
        }

        if (strcmp(tok, "eigcal-lines") == 0) {
            perr(ps, "a second header: join files by their records, not their headers");
            goto out;
        }
        if (strcmp(tok, "image") == 0) {
            if (have_image) {
                perr(ps, "a second `image` record: give the image size once");
                goto out;
            }
            if (parse_int(ps, next_token(&p), "image width", &ls->width) != 0 ||
                parse_int(ps, next_token(&p), "image height", &ls->height) != 0)
                goto out;
            if (ls->width <= 0 || ls->height <= 0) {
                perr(ps, "image size %d x %d: width and height must be positive", ls->width,
                     ls->height);
                goto out;
            }
            if (no_more(ps, &p, "`image W H`") != 0)
                goto out;
            have_image = 1;
            after_points = 0;
            continue;
        }
        if (!is_keyword(tok)) {
            if (after_points && looks_numeric(tok)) {
                perr(ps, "an extra point row after the %d points announced by `line %d %d` at "
                         "line %d: fix the count in that record",
                     line_declared, line_gid, line_declared, line_lineno);
            } else if (looks_numeric(tok)) {
                perr(ps, "a point row outside any line: points follow a `line G N` record");
            } else {
                perr(ps, "unknown keyword `%s`: expected image, group, ortho or line", tok);
            }
            goto out;
        }
        if (!have_image) {
            perr(ps, "`%s` before the image size: put `image W H` right after the header", tok);
            goto out;
        }
        after_points = 0;
        if (strcmp(tok, "group") == 0) {
            int id, g;
            if (parse_int(ps, next_token(&p), "group ID", &id) != 0)
                goto out;
            if (id < 0) {
                perr(ps, "group ID %d: group IDs are non-negative integers (-1 in a `line` "
                         "record means no group)",
                     id);
                goto out;
            }
            g = eigcal_lineset_add_group(ls, id, trim(p));
            if (g == -EEXIST) {
                perr(ps, "duplicate group ID %d: each `group` record needs its own ID", id);
                goto out;
            }
            if (g < 0) {
                perr(ps, "cannot store group %d (out of memory)", id);
                rc = -ENOMEM;
                goto out;
            }
            continue;
        }
        if (strcmp(tok, "ortho") == 0) {
            int a, b, ga, gb, r;
            if (parse_int(ps, next_token(&p), "ortho group A", &a) != 0 ||
                parse_int(ps, next_token(&p), "ortho group B", &b) != 0)
                goto out;
            if (no_more(ps, &p, "`ortho A B`") != 0)
                goto out;
            ga = eigcal_lineset_group_index(ls, a);
            gb = eigcal_lineset_group_index(ls, b);
            if (ga < 0 || gb < 0) {
                perr(ps, "ortho names group %d, which is not declared: declare `group %d` before "
                         "the `ortho` record",
                     ga < 0 ? a : b, ga < 0 ? a : b);
                goto out;
            }
            if (a == b) {
                perr(ps, "ortho pairs group %d with itself: name two different groups", a);
                goto out;
            }
            r = eigcal_lineset_add_ortho(ls, ga, gb);
            if (r == -EEXIST) {
                perr(ps, "duplicate ortho pair %d %d: give each pair once", a, b);
                goto out;
            }
            if (r != 0) {
                perr(ps, "cannot store the ortho pair (out of memory)");
                rc = r;
                goto out;
            }
            continue;
        }
        /* line G N */
        {
            int gid, npts, g = -1;
            if (parse_int(ps, next_token(&p), "line group", &gid) != 0 ||
                parse_int(ps, next_token(&p), "line point count", &npts) != 0)
                goto out;
            if (no_more(ps, &p, "`line G N`") != 0)
                goto out;
            if (gid != -1) {
                g = eigcal_lineset_group_index(ls, gid);
                if (g < 0) {
                    perr(ps, "line names group %d, which is not declared: declare `group %d` "
                             "before the lines that use it (or use -1 for no group)",
                         gid, gid);
                    goto out;
                }
            }
            if (npts < EIGCAL_LINES_MIN_POINTS) {
                perr(ps, "line has %d points: too few points (at least %d are needed to fit a "
                         "line): drop it or add points",
                     npts, EIGCAL_LINES_MIN_POINTS);
                goto out;
            }
            if (line_begin(ls, g) != 0) {
                perr(ps, "too many lines (out of memory)");
                rc = -ENOMEM;
                goto out;
            }
            remaining = npts;
            line_lineno = ps->lineno;
            line_declared = npts;
            line_gid = gid;
        }
    }

    ps->lineno = 0;
    if (!have_header) {
        perr(ps, "empty file: expected the header `eigcal-lines %d`", EIGCAL_LINES_VERSION);
        goto out;
    }
    if (!have_image) {
        perr(ps, "missing `image W H` record: put it right after the header");
        goto out;
    }
    if (ls->nlines < EIGCAL_LINES_MIN_LINES) {
        perr(ps, "only %d line%s: too few lines to calibrate (at least %d are needed): extract "
                 "more lines or add views",
             ls->nlines, ls->nlines == 1 ? "" : "s", EIGCAL_LINES_MIN_LINES);
        goto out;
    }
    rc = 0;
out:
    free(buf);
    return rc;
}

/* eigcal_lineset_parse as an eigcal_file_parser. */
static int parse_file(const char *text, size_t len, const char *name, void *ls, char *err,
                      size_t errlen)
{
    return eigcal_lineset_parse(text, len, name, ls, err, errlen);
}

int eigcal_lineset_parse(const char *text, size_t len, const char *name,
                         struct eigcal_lineset *ls, char *err, size_t errlen)
{
    struct parser ps;
    int rc;

    ps.name = name != NULL ? name : "lines";
    ps.lineno = 0;
    ps.err = err;
    ps.errlen = errlen;
    eigcal_lineset_init(ls, 0, 0);
    if (text == NULL && len > 0) {
        eigcal_set_err(err, errlen, "%s: no text", ps.name);
        return -EINVAL;
    }
    rc = parse_body(&ps, text != NULL ? text : "", len, ls);
    if (rc != 0)
        eigcal_lineset_free(ls);
    return rc;
}

int eigcal_lineset_read(const char *path, struct eigcal_lineset *ls, char *err, size_t errlen)
{
    eigcal_lineset_init(ls, 0, 0);
    return eigcal_file_parse_max(path, EIGCAL_LINES_MAX_BYTES, "lines file", parse_file, ls, err,
                                 errlen);
}

/* ---- writer ---- */

struct strbuf {
    char *s;
    size_t len, cap;
    int oom;
};

static void sb_add(struct strbuf *sb, const char *s, size_t n)
{
    if (sb->oom)
        return;
    if (grow((void **)&sb->s, &sb->cap, sb->len + n + 1, 1) != 0) {
        sb->oom = 1;
        return;
    }
    memcpy(sb->s + sb->len, s, n);
    sb->len += n;
    sb->s[sb->len] = '\0';
}

static void sb_printf(struct strbuf *sb, const char *fmt, ...)
{
    char tmp[128];
    va_list ap;
    int n;

    va_start(ap, fmt);
    n = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (n < 0 || (size_t)n >= sizeof tmp) {
        sb->oom = 1; /* never happens for the short records printed through here */
        return;
    }
    sb_add(sb, tmp, (size_t)n);
}

/* The shortest of %.15g..%.17g that strtod maps back to v exactly (17 significant digits
 * always suffice for a double), so files stay readable: 312.25 rather than
 * 312.25000000000000. */
static int format_exact(char *out, size_t outlen, double v)
{
    int prec;

    for (prec = 15; prec <= 17; prec++) {
        snprintf(out, outlen, "%.*g", prec, v);
        if (strtod(out, NULL) == v)
            break;
    }
    return (int)strlen(out);
}

static int check_set(const struct eigcal_lineset *ls, char *err, size_t errlen)
{
    int k, g, i;

    if (ls->width <= 0 || ls->height <= 0) {
        eigcal_set_err(err, errlen, "image size %d x %d: width and height must be positive",
                       ls->width, ls->height);
        return -EINVAL;
    }
    if (ls->nlines < 0 || ls->npoints < 0 || ls->ngroups < 0 || ls->northo < 0 ||
        (ls->nlines > 0 && (ls->line_start == NULL || ls->line_group == NULL || ls->xy == NULL)) ||
        (ls->ngroups > 0 && ls->group_id == NULL) || (ls->northo > 0 && ls->ortho == NULL)) {
        eigcal_set_err(err, errlen, "inconsistent line set (negative counts or missing arrays)");
        return -EINVAL;
    }
    if (ls->nlines > 0 && (ls->line_start[0] != 0 || ls->line_start[ls->nlines] != ls->npoints)) {
        eigcal_set_err(err, errlen, "inconsistent line set: line offsets do not span the points");
        return -EINVAL;
    }
    for (k = 0; k < ls->nlines; k++) {
        if (ls->line_start[k + 1] - ls->line_start[k] < 1) {
            eigcal_set_err(err, errlen, "line %d has no points", k);
            return -EINVAL;
        }
        if (ls->line_group[k] < -1 || ls->line_group[k] >= ls->ngroups) {
            eigcal_set_err(err, errlen, "line %d has group index %d, not in -1..%d", k,
                           ls->line_group[k], ls->ngroups - 1);
            return -EINVAL;
        }
    }
    for (g = 0; g < ls->ngroups; g++) {
        if (ls->group_id[g] < 0 ||
            (ls->group_attrs != NULL && ls->group_attrs[g] != NULL &&
             !attrs_ok(ls->group_attrs[g]))) {
            eigcal_set_err(err, errlen, "group %d: negative ID or attributes with a newline or '#'",
                           g);
            return -EINVAL;
        }
    }
    for (i = 0; i < 2 * ls->northo; i++) {
        if (ls->ortho[i] < 0 || ls->ortho[i] >= ls->ngroups) {
            eigcal_set_err(err, errlen, "ortho pair %d names group index %d, not in 0..%d", i / 2,
                           ls->ortho[i], ls->ngroups - 1);
            return -EINVAL;
        }
    }
    for (i = 0; i < 2 * ls->npoints; i++) {
        if (!isfinite(ls->xy[i])) {
            eigcal_set_err(err, errlen, "point %d has a non-finite coordinate", i / 2);
            return -EINVAL;
        }
    }
    return 0;
}

int eigcal_lineset_format(const struct eigcal_lineset *ls, char **text, size_t *len, char *err,
                          size_t errlen)
{
    struct strbuf sb = {NULL, 0, 0, 0};
    char num[64];
    int k, g, i, n, rc;

    *text = NULL;
    if (len != NULL)
        *len = 0;
    rc = check_set(ls, err, errlen);
    if (rc != 0)
        return rc;
    sb_printf(&sb, "eigcal-lines %d\nimage %d %d\n", EIGCAL_LINES_VERSION, ls->width, ls->height);
    for (g = 0; g < ls->ngroups; g++) {
        const char *attrs = ls->group_attrs != NULL && ls->group_attrs[g] != NULL
                                ? ls->group_attrs[g] : "";
        sb_printf(&sb, "group %d", ls->group_id[g]);
        if (attrs[0] != '\0') {
            sb_add(&sb, " ", 1);
            sb_add(&sb, attrs, strlen(attrs));
        }
        sb_add(&sb, "\n", 1);
    }
    for (i = 0; i < ls->northo; i++)
        sb_printf(&sb, "ortho %d %d\n", ls->group_id[ls->ortho[2 * i]],
                  ls->group_id[ls->ortho[2 * i + 1]]);
    for (k = 0; k < ls->nlines; k++) {
        int g0 = ls->line_group[k];
        sb_printf(&sb, "line %d %d\n", g0 < 0 ? -1 : ls->group_id[g0],
                  ls->line_start[k + 1] - ls->line_start[k]);
        for (i = ls->line_start[k]; i < ls->line_start[k + 1]; i++) {
            n = format_exact(num, sizeof num, ls->xy[2 * i]);
            sb_add(&sb, num, (size_t)n);
            sb_add(&sb, " ", 1);
            n = format_exact(num, sizeof num, ls->xy[2 * i + 1]);
            sb_add(&sb, num, (size_t)n);
            sb_add(&sb, "\n", 1);
        }
    }
    if (sb.oom) {
        free(sb.s);
        eigcal_set_err(err, errlen, "out of memory formatting the lines file");
        return -ENOMEM;
    }
    *text = sb.s;
    if (len != NULL)
        *len = sb.len;
    return 0;
}

int eigcal_lineset_write(const char *path, const struct eigcal_lineset *ls, char *err,
                         size_t errlen)
{
    char *text;
    size_t len;
    int rc;

    rc = eigcal_lineset_format(ls, &text, &len, err, errlen);
    if (rc != 0)
        return rc;
    rc = eigcal_atomic_write_buffer(path, text, len, err, errlen);
    free(text);
    return rc;
}
