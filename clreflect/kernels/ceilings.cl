/* ceilings.cl: this device's roofline ceilings, memory bandwidth and vector arithmetic.
 *
 * Consumes: src   float16 x n (copy_float16), any values
 *           data  float16 x n (madd_float16), any finite values
 * Produces: dst   float16 x n, a copy of src
 *           data  float16 x n: each element a becomes the sum over k = 0..7 of
 *                 x_k = a + k after CLR_MADD_ITERS rounds of x_k = x_k * b + c
 * Invariants: every work-item touches its own 64-byte element only; `b`, `c` are kernel
 * arguments, so the compiler cannot fold the arithmetic away.
 * Knobs: CLR_WG_CEIL (64) work-group size, CLR_MADD_ITERS (256).
 */
#ifndef CLR_WG_CEIL
#define CLR_WG_CEIL 64
#endif
#ifndef CLR_MADD_ITERS
#define CLR_MADD_ITERS 256
#endif

__kernel __attribute__((reqd_work_group_size(CLR_WG_CEIL, 1, 1)))
void copy_float16(__global const float16 *restrict src, __global float16 *restrict dst)
{
    int i = get_global_id(0);
    dst[i] = src[i];
}

/* Written as a * b + c, not with the fused multiply-add builtins: PoCL 3.0 maps those to slow
 * scalar calls. Eight independent chains hide the multiply-add latency, as a throughput
 * ceiling requires, and they are eight named variables: kept in a private array, PoCL
 * stores them to memory on every update and the kernel measures a third of the peak. */
#define CLR_MADD_STEP(x) x = x * b + c
__kernel __attribute__((reqd_work_group_size(CLR_WG_CEIL, 1, 1)))
void madd_float16(__global float16 *restrict data, float b, float c)
{
    int i = get_global_id(0);
    float16 a = data[i];
    float16 x0 = a, x1 = a + 1.0f, x2 = a + 2.0f, x3 = a + 3.0f, x4 = a + 4.0f, x5 = a + 5.0f, x6 = a + 6.0f,
            x7 = a + 7.0f;
    for (int it = 0; it < CLR_MADD_ITERS; ++it) {
        CLR_MADD_STEP(x0);
        CLR_MADD_STEP(x1);
        CLR_MADD_STEP(x2);
        CLR_MADD_STEP(x3);
        CLR_MADD_STEP(x4);
        CLR_MADD_STEP(x5);
        CLR_MADD_STEP(x6);
        CLR_MADD_STEP(x7);
    }
    data[i] = ((x0 + x1) + (x2 + x3)) + ((x4 + x5) + (x6 + x7));
}
