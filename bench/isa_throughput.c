// What this machine's cores do per cycle: the clock (from a chain of dependent integer
// multiplications, 3 cycles each), the throughput of 512- and 256-bit fused multiply-adds
// (12 independent chains), and the reciprocal throughput of 512-bit square roots and
// divisions. docs/PERFORMANCE.md uses these figures to bound the singular-value kernel.
//
//   gcc -O2 -mavx512f -mfma bench/isa_throughput.c -o /tmp/isa && /tmp/isa
#include <immintrin.h>
#include <stdio.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

#define R12(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11)
#define R8(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7)

int main(void) {
    const long n = 100000000;
    double o[8], sink = 0;

    // imul has a latency of 3 cycles (an add of an immediate can be folded away by the
    // renamer, so it would not measure the clock).
    long v = 3;
    double t = now();
    for (long i = 0; i < n; i++) {
        __asm__ volatile("imul %0, %0\n\timul %0, %0\n\timul %0, %0\n\timul %0, %0" : "+r"(v));
    }
    double ghz = (n * 4.0 * 3.0) / (now() - t) / 1e9;
    printf("clock                      %.2f GHz\n", ghz);

#define ZA(i) __m512d a##i = _mm512_set1_pd(1.0 + i * 1e-9);
#define YB(i) __m256d b##i = _mm256_set1_pd(1.0 + i * 1e-9);
    R12(ZA) R12(YB)
    const __m512d m = _mm512_set1_pd(0.9999999), c = _mm512_set1_pd(1e-7);
    const __m256d m2 = _mm256_set1_pd(0.9999999), c2 = _mm256_set1_pd(1e-7);
#define FA(i) a##i = _mm512_fmadd_pd(a##i, m, c);
#define FB(i) b##i = _mm256_fmadd_pd(b##i, m2, c2);
    t = now();
    for (long i = 0; i < n; i++) { R12(FA) }
    double tz = now() - t;
    t = now();
    for (long i = 0; i < n; i++) { R12(FB) }
    double ty = now() - t;
#define SA(i) _mm512_storeu_pd(o, a##i); sink += o[0];
#define SB(i) _mm256_storeu_pd(o, b##i); sink += o[0];
    R12(SA) R12(SB)
    printf("vfmadd zmm (8 lanes)       %.2f per cycle\n", n * 12 / tz / 1e9 / ghz);
    printf("vfmadd ymm (4 lanes)       %.2f per cycle\n", n * 12 / ty / 1e9 / ghz);

    const long k = 20000000;
#define SQ(i) __m512d s##i = _mm512_set1_pd(2.0 + i);
#define DV(i) __m512d d##i = _mm512_set1_pd(2.0 + i);
    R8(SQ) R8(DV)
    const __m512d den = _mm512_set1_pd(1.0000001);
#define FS(i) s##i = _mm512_sqrt_pd(s##i);
#define FD(i) d##i = _mm512_div_pd(d##i, den);
    t = now();
    for (long i = 0; i < k; i++) { R8(FS) }
    double ts = now() - t;
    t = now();
    for (long i = 0; i < k; i++) { R8(FD) }
    double td = now() - t;
#define SS(i) _mm512_storeu_pd(o, s##i); sink += o[0]; _mm512_storeu_pd(o, d##i); sink += o[0];
    R8(SS)
    printf("vsqrtpd zmm                %.1f cycles each (8 independent chains)\n", ts / (k * 8) * 1e9 * ghz);
    printf("vdivpd zmm                 %.1f cycles each (8 independent chains)\n", td / (k * 8) * 1e9 * ghz);
    printf("(checksum %g)\n", sink);
    return 0;
}
