/*
 * A remap table and its buffers, laid out and built for one (model, view, bounds), for the
 * suites that build tables (test_remap, test_lut_check):
 *
 *   struct tu_table bt;
 *   tu_table_build(&bt, EIGCAL_REMAP_MESH, 4, &m, &v, &b);   layout + build, asserted
 *   ... bt.t, bt.map, bt.frac (NULL for formats without one), bt.mask ...
 *   tu_table_free(&bt);
 *
 * Header-only (static inline): it calls cmocka, and the .c files of tests/support are also
 * linked into the bench programs, which do not link cmocka.
 */
#ifndef EIGCAL_TU_REMAP_FIXTURE_H
#define EIGCAL_TU_REMAP_FIXTURE_H

#include <stdlib.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "eigcal/remap.h"

struct tu_table {
    struct eigcal_remap_table t;
    void *map;
    uint16_t *frac;
    uint8_t *mask;
};

/* Lay out a table of the format (m_log2 as eigcal_remap_layout takes it) for the view, take
 * zeroed buffers of the sizes the layout gives and build it; every step is asserted. */
static inline void tu_table_build(struct tu_table *bt, int format, int m_log2,
                                  const struct eigcal_model *m, const struct eigcal_view *v,
                                  const struct eigcal_view_bounds *b)
{
    assert_int_equal(eigcal_remap_layout(&bt->t, format, v->width, v->height, m_log2),
                     EIGCAL_OK);
    bt->map = calloc(1, bt->t.map_bytes);
    bt->frac = bt->t.frac_bytes ? calloc(1, bt->t.frac_bytes) : NULL;
    bt->mask = calloc(1, bt->t.mask_bytes);
    assert_non_null(bt->map);
    assert_non_null(bt->mask);
    assert_int_equal(eigcal_remap_build(&bt->t, m, v, b, bt->map, bt->frac, bt->mask),
                     EIGCAL_OK);
}

static inline void tu_table_free(struct tu_table *bt)
{
    free(bt->map);
    free(bt->frac);
    free(bt->mask);
}

#endif
