#include "rng.h"

uint64_t tu_splitmix64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return z ^ (z >> 31);
}

uint64_t tu_splitmix_next(struct tu_splitmix *g)
{
    return tu_splitmix64(&g->s);
}

double tu_rng_unit(uint64_t r)
{
    return (double)(r >> 11) / 9007199254740992.0;
}

void tu_xoshiro_seed(struct tu_xoshiro *x, uint64_t seed)
{
    int i;
    for (i = 0; i < 4; ++i)
        x->s[i] = tu_splitmix64(&seed);
}

static uint64_t rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

uint64_t tu_xoshiro_next(struct tu_xoshiro *x)
{
    uint64_t *s = x->s;
    uint64_t result = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

uint64_t tu_lcg64(uint64_t *state)
{
    *state = *state * 6364136223846793005u + 1442695040888963407u;
    return *state;
}
