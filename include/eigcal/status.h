/*
 * eigcal/status.h: the status codes every eigcal function returns.
 *
 *   int rc = eigcal_eig3_sym(A, w, V);
 *   if (rc != EIGCAL_OK) show_error(eigcal_strerror(rc));   (a static English string)
 *
 * EIGCAL_OK is zero; every failure is a negative code. eigcal_strerror() returns a static
 * string and never fails (unknown codes give "unknown eigcal status").
 */
#ifndef EIGCAL_STATUS_H
#define EIGCAL_STATUS_H

#ifdef __cplusplus
extern "C" {
#endif

enum eigcal_status {
    EIGCAL_OK = 0,
    EIGCAL_EINVAL = -1,     /* an argument is out of range or inconsistent */
    EIGCAL_ENONFINITE = -2, /* a NaN or infinity in the input or in an intermediate result */
    EIGCAL_EDOMAIN = -3,    /* a point or angle outside the lens model's valid branch */
    EIGCAL_ENOMEM = -4,     /* the caller's workspace is too small (ask the size query) */
    EIGCAL_ESINGULAR = -5,  /* a matrix is not positive definite / the system is singular */
    EIGCAL_ENOCONV = -6,    /* an iteration did not converge */
    EIGCAL_EDATA = -7,      /* too few points, lines or groups for what was asked */
    EIGCAL_EFORMAT = -8     /* a table or buffer does not have the layout asked for */
};

/* A static English description of a status code. */
const char *eigcal_strerror(int status);

#ifdef __cplusplus
}
#endif
#endif
