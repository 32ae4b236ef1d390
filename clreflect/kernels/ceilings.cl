/* ceilings.cl: this device's roofline ceilings, memory bandwidth and vector arithmetic.
 *
 * Consumes: src   float16 x n (copy_float16), any values
 *           data  float16 x n (madd_float16), any finite values
 * Produces: dst   float16 x n, a copy of src
 *           data  float16 x n, each element after CLR_MADD_ITERS rounds of
 *                 CLR_MADD_CHAINS independent x = x * b + c updates (summed)
 * Invariants: every work-item touches its own 64-byte element only; `b`, `c` are kernel
 * arguments, so the compiler cannot fold the arithmetic away.
 * Knobs: CLR_WG_CEIL (64) work-group size, CLR_MADD_ITERS (256), CLR_MADD_CHAINS (8).
 */
#ifndef CLR_WG_CEIL
#define CLR_WG_CEIL 64
#endif
#ifndef CLR_MADD_ITERS
#define CLR_MADD_ITERS 256
#endif
#ifndef CLR_MADD_CHAINS
#define CLR_MADD_CHAINS 8
#endif

__kernel __attribute__((reqd_work_group_size(CLR_WG_CEIL, 1, 1)))
void copy_float16(__global const float16 *restrict src, __global float16 *restrict dst)
{
    int i = get_global_id(0);
    dst[i] = src[i];
}

/* Written as a * b + c, not with the fused multiply-add builtins: PoCL 3.0 maps those to slow
 * scalar calls. Independent chains hide the multiply-add latency, as a throughput ceiling
 * requires. */
__kernel __attribute__((reqd_work_group_size(CLR_WG_CEIL, 1, 1)))
void madd_float16(__global float16 *restrict data, float b, float c)
{
    int i = get_global_id(0);
    float16 x[CLR_MADD_CHAINS];
    float16 a = data[i];
    for (int k = 0; k < CLR_MADD_CHAINS; ++k)
        x[k] = a + (float)k;
    for (int it = 0; it < CLR_MADD_ITERS; ++it)
        for (int k = 0; k < CLR_MADD_CHAINS; ++k)
            x[k] = x[k] * b + c;
    float16 sum = x[0];
    for (int k = 1; k < CLR_MADD_CHAINS; ++k)
        sum += x[k];
    data[i] = sum;
}
