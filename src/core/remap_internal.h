/*
 * core/remap_internal.h: what the remap files share inside the core (not installed):
 * remap_build.c (layout and table building), remap_run.c (coordinate decoding and the
 * integer runtime), remap_pack.c (the binary pack reader) and remap_exact.c (the reference
 * renderer).
 */
#ifndef EIGCAL_CORE_REMAP_INTERNAL_H
#define EIGCAL_CORE_REMAP_INTERNAL_H

#include <stdint.h>

#include "eigcal/remap.h"

#define Q8 8
#define MESH_CLAMP (1L << 22)  /* Q.8 node range, +-16384 px */

/* floor(n / d) for d > 0, without relying on the sign behaviour of / or >>. */
static inline int32_t floor_div(int32_t n, int32_t d)
{
    int32_t q = n / d;
    if (n % d != 0 && n < 0) q--;
    return q;
}

/* Output position of node i along an axis of length n. */
static inline int node_pos(const struct eigcal_remap_table *t, int i, int n)
{
    int p = i << t->mesh_log2;
    if (t->format == EIGCAL_REMAP_DW100 && p > n) p = n;
    return p;
}

#endif
