/*
 * core/lane2.h: two doubles handled as one value, lane by lane (not installed): an SSE2
 * register on x86-64, a pair of doubles elsewhere, with the same IEEE operations in each
 * lane (no contraction: the core is ISO C), so that both give the same bits. The fit's
 * derivative pass (cost.c) and its point factors (model_internal.h) run two points at a time
 * with it. Host builds only (EIGCAL_SMALL has no use for it).
 */
#ifndef EIGCAL_CORE_LANE2_H
#define EIGCAL_CORE_LANE2_H

#if defined(__SSE2__)
#include <emmintrin.h>
typedef __m128d lane2;
static inline lane2 l2_add(lane2 a, lane2 b) { return _mm_add_pd(a, b); }
static inline lane2 l2_sub(lane2 a, lane2 b) { return _mm_sub_pd(a, b); }
static inline lane2 l2_mul(lane2 a, lane2 b) { return _mm_mul_pd(a, b); }
static inline lane2 l2_div(lane2 a, lane2 b) { return _mm_div_pd(a, b); }
static inline lane2 l2_neg(lane2 a) { return _mm_xor_pd(a, _mm_set1_pd(-0.0)); }
static inline lane2 l2_set(double a) { return _mm_set1_pd(a); }
static inline lane2 l2_zero(void) { return _mm_setzero_pd(); }
/* lane 0 from *p, lane 1 from *q */
static inline lane2 l2_load(const double *p, const double *q) { return _mm_loadh_pd(_mm_load_sd(p), q); }
static inline void l2_store(lane2 a, double *p, double *q) { _mm_storel_pd(p, a); _mm_storeh_pd(q, a); }
static inline double l2_sum(lane2 a) { return _mm_cvtsd_f64(_mm_add_sd(a, _mm_unpackhi_pd(a, a))); }
/* per lane: a > t ? x : y */
static inline lane2 l2_gt_sel(lane2 a, double t, lane2 x, lane2 y)
{
    const __m128d m = _mm_cmpgt_pd(a, _mm_set1_pd(t));
    return _mm_or_pd(_mm_and_pd(m, x), _mm_andnot_pd(m, y));
}
#else
typedef struct { double a, b; } lane2;
static inline lane2 l2_make(double a, double b) { lane2 r; r.a = a; r.b = b; return r; }
static inline lane2 l2_add(lane2 x, lane2 y) { return l2_make(x.a + y.a, x.b + y.b); }
static inline lane2 l2_sub(lane2 x, lane2 y) { return l2_make(x.a - y.a, x.b - y.b); }
static inline lane2 l2_mul(lane2 x, lane2 y) { return l2_make(x.a * y.a, x.b * y.b); }
static inline lane2 l2_div(lane2 x, lane2 y) { return l2_make(x.a / y.a, x.b / y.b); }
static inline lane2 l2_neg(lane2 x) { return l2_make(-x.a, -x.b); }
static inline lane2 l2_set(double a) { return l2_make(a, a); }
static inline lane2 l2_zero(void) { return l2_make(0.0, 0.0); }
static inline lane2 l2_load(const double *p, const double *q) { return l2_make(*p, *q); }
static inline void l2_store(lane2 x, double *p, double *q) { *p = x.a; *q = x.b; }
static inline double l2_sum(lane2 x) { return x.a + x.b; }
static inline lane2 l2_gt_sel(lane2 a, double t, lane2 x, lane2 y)
{
    return l2_make(a.a > t ? x.a : y.a, a.b > t ? x.b : y.b);
}
#endif

#endif
