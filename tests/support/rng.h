/*
 * Fixed-seed pseudo-random generators for the test suites (reproducible across runs and
 * machines; not for anything else).
 *
 *   struct tu_splitmix g = {12345u};            splitmix64: the state is one word
 *   double u = tu_rng_unit(tu_splitmix_next(&g));   uniform in [0, 1)
 *
 *   struct tu_xoshiro x;                        xoshiro256**, seeded by splitmix64
 *   tu_xoshiro_seed(&x, 42);
 *   uint64_t r = tu_xoshiro_next(&x);
 */
#ifndef EIGCAL_TU_RNG_H
#define EIGCAL_TU_RNG_H

#include <stdint.h>

/* splitmix64 (Steele, Lea and Flood): advance *state and return the next output. */
uint64_t tu_splitmix64(uint64_t *state);

/* A splitmix64 generator whose state is in a struct (seed it by initialising s). */
struct tu_splitmix {
    uint64_t s;
};

uint64_t tu_splitmix_next(struct tu_splitmix *g);

/* The 53 high bits of r as a double uniform in [0, 1). */
double tu_rng_unit(uint64_t r);

/* xoshiro256** (Blackman and Vigna). */
struct tu_xoshiro {
    uint64_t s[4];
};

/* The four state words from four splitmix64 outputs of seed. */
void tu_xoshiro_seed(struct tu_xoshiro *x, uint64_t seed);

uint64_t tu_xoshiro_next(struct tu_xoshiro *x);

/* The 64-bit linear congruential step of Knuth's MMIX (multiplier 6364136223846793005,
 * increment 1442695040888963407): advance *state and return the new state. */
uint64_t tu_lcg64(uint64_t *state);

#endif
