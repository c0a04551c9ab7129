/*
 * host/util/errors.h: the one error convention of the host code (src/host and tools).
 *
 * - A host function returns 0 on success (or a non-negative count or index where its header
 *   says so) and a negative errno value on failure:
 *     -EINVAL  bad data or arguments: a malformed file, a value out of range, an
 *              inconsistent structure;
 *     -ENOMEM  a failed allocation;
 *     -EDOM    a point, angle or model outside the lens model's valid domain;
 *     -ERANGE  a singular system (a matrix that is not positive definite);
 *     -ETIME   an iteration that did not converge in the iterations allowed;
 *     -ENODATA too few points, lines or groups for what was asked;
 *     -ENOENT, -EACCES, -EISDIR, -EIO, ...  what the system call said (its own -errno;
 *              -EIO when the C library gives no errno, e.g. a short fwrite).
 *   Never -1 (strerror would read it as EPERM) and never a core EIGCAL_E* code.
 * - A function that takes  char *err, size_t errlen  also writes a message there, naming the
 *   file and what is wrong (eigcal_set_err); callers print it with their context
 *   ("eigcal-TOOL: error: MSG") and test the code only for the cases they treat apart.
 * - Core status codes never leave a host function: map them with eigcal_host_errno() and
 *   put eigcal_strerror(status) in the message.
 * - A caller passes a callee's negative code on unchanged (rc = f(...); if (rc < 0) return
 *   rc;) unless it knows better.
 *
 *   int rc = eigcal_model_fit(...);                     (a core call)
 *   if (rc != EIGCAL_OK) {
 *       eigcal_set_err(err, errlen, "cannot fit the model: %s", eigcal_strerror(rc));
 *       return eigcal_host_errno(rc);
 *   }
 */
#ifndef EIGCAL_HOST_ERRORS_H
#define EIGCAL_HOST_ERRORS_H

#include <errno.h>

#include "eigcal/status.h"

/* The host code of a core status, one case per enum eigcal_status value:
 *   EIGCAL_OK 0 (and any non-negative value, unchanged)   EIGCAL_ENOMEM     -ENOMEM
 *   EIGCAL_EINVAL     -EINVAL                               EIGCAL_ESINGULAR  -ERANGE
 *   EIGCAL_ENONFINITE -EINVAL (bad data)                    EIGCAL_ENOCONV    -ETIME
 *   EIGCAL_EDOMAIN    -EDOM                                 EIGCAL_EDATA      -ENODATA
 *   EIGCAL_EFORMAT    -EINVAL (a wrong table layout)        any other negative -EINVAL
 * The codes a caller may treat apart (a singular Hessian whose results are still filled in,
 * an unconverged but usable fit, too few data) stay distinct. */
static inline int eigcal_host_errno(int status)
{
    switch (status) {
    case EIGCAL_ENOMEM:
        return -ENOMEM;
    case EIGCAL_EDOMAIN:
        return -EDOM;
    case EIGCAL_ESINGULAR:
        return -ERANGE;
    case EIGCAL_ENOCONV:
        return -ETIME;
    case EIGCAL_EDATA:
        return -ENODATA;
    case EIGCAL_EINVAL:
    case EIGCAL_ENONFINITE:
    case EIGCAL_EFORMAT:
        return -EINVAL;
    default:
        return status >= 0 ? status : -EINVAL;
    }
}

#endif
