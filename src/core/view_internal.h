/*
 * core/view_internal.h: view helpers shared inside the core (not installed).
 */
#ifndef EIGCAL_CORE_VIEW_INTERNAL_H
#define EIGCAL_CORE_VIEW_INTERNAL_H

#include "eigcal/view.h"

/* Like eigcal_view_source with bounds b (not NULL), but the point is always written: for a
 * ray beyond the lens limit it is the image point with theta clipped to b->theta_lens (a
 * continuous extension of the map). Returns EIGCAL_OK when the pixel is valid,
 * EIGCAL_EDOMAIN when it is not, other codes for NaN or a bad view. */
int eigcal_view_source_ext(const struct eigcal_model *m, const struct eigcal_view *v,
                           const struct eigcal_view_bounds *b, double x, double y, double *sx,
                           double *sy);

#endif
