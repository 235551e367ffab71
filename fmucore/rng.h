/* rng.h: counter-based random numbers for the project's FMUs (header only).
 *
 * Draw number n of stream `seed` is SplitMix64's n-th output for that seed:
 *
 *     state_n = mix(seed) + (n + 1) * 0x9E3779B97F4A7C15   (mod 2^64)
 *     bits_n  = mix(state_n)
 *
 * with mix() SplitMix64's output function (Steele, Lea and Flood, "Fast
 * splittable pseudorandom number generators", OOPSLA 2014; the constants are
 * those of Java's SplittableRandom). Because a draw is a pure function of
 * (seed, n), an FMU can tie its draws to what it is asked for (the sample
 * index, the leg, the coordinate) rather than to how often it was called: two
 * importers that set or read an input a different number of times still see
 * the same noise, and an FMU state is only the counters.
 */
#ifndef FMUCORE_RNG_H
#define FMUCORE_RNG_H

#include <math.h>
#include <stdint.h>

static inline uint64_t rng_mix(uint64_t z)
{
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

/* 64 random bits: draw n of the stream of `seed` */
static inline uint64_t rng_bits(uint64_t seed, uint64_t n)
{
    return rng_mix(rng_mix(seed) + (n + 1) * UINT64_C(0x9E3779B97F4A7C15));
}

/* uniform on [0, 1), 53 bits */
static inline double rng_uniform(uint64_t seed, uint64_t n)
{
    return (double)(rng_bits(seed, n) >> 11) * 0x1.0p-53;
}

/* standard normal from draws n and n + 1 (Box-Muller; 1 - u keeps the logarithm finite) */
static inline double rng_normal(uint64_t seed, uint64_t n)
{
    const double two_pi = 6.283185307179586476925286766559;
    double u1 = 1.0 - rng_uniform(seed, n), u2 = rng_uniform(seed, n + 1);
    return sqrt(-2.0 * log(u1)) * cos(two_pi * u2);
}

#endif
