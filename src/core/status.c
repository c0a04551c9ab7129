#include "eigcal/status.h"

const char *eigcal_strerror(int status)
{
    switch (status) {
    case EIGCAL_OK: return "success";
    case EIGCAL_EINVAL: return "invalid argument";
    case EIGCAL_ENONFINITE: return "non-finite value (NaN or infinity)";
    case EIGCAL_EDOMAIN: return "outside the lens model's valid range";
    case EIGCAL_ENOMEM: return "workspace too small";
    case EIGCAL_ESINGULAR: return "singular or indefinite matrix";
    case EIGCAL_ENOCONV: return "iteration did not converge";
    case EIGCAL_EDATA: return "too few data for the request";
    case EIGCAL_EFORMAT: return "unsupported table or buffer layout";
    default: return "unknown eigcal status";
    }
}
