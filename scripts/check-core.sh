#!/bin/sh
# Prove that the core library calls no allocator, stdio, exit or errno: every undefined
# symbol of libeigcal.a must be from the math library (or the compiler's own helpers).
set -u
lib=${1:?usage: check-core.sh libeigcal.a}
undef=$(nm -u "$lib" | awk 'NF==2 && $1=="U" {print $2}' | sort -u)
bad=""
for s in $undef; do
    case "$s" in
        sqrt|cbrt|sin|cos|sincos|tan|atan|atan2|asin|acos|exp|log|fabs|hypot|pow|floor|ceil|fmod|round|lround|isnan|__isnan|memset|memcpy|memmove|strcmp) ;;
        eigcal_*) ;;
        __stack_chk_fail|_GLOBAL_OFFSET_TABLE_) ;;
        # the CPU features libgcc reads once at start-up, for __builtin_cpu_supports (the
        # x86-64 remap path of src/core/remap_run.c): read-only, no state of ours
        __cpu_model|__cpu_features2) ;;
        *) bad="$bad $s" ;;
    esac
done
echo "core undefined symbols:" $undef
if [ -n "$bad" ]; then
    echo "check-core: error: the core calls functions outside libm:$bad" >&2
    exit 1
fi
for s in malloc calloc realloc free printf fprintf puts fopen exit abort __errno_location errno; do
    if echo "$undef" | grep -qx "$s"; then echo "check-core: error: $s" >&2; exit 1; fi
done
echo "check-core: the core uses no heap, stdio, exit or errno"
