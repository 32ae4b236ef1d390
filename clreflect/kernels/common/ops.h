/* ops.h: min, max and clamp as operators, for scalars and vectors alike.
 *
 * PoCL 3.0 calls most OpenCL builtins out of line -- select, min, max, clamp, fabs,
 * floor, any, all, isgreater and vload/vstore on private arrays included (objdump of its
 * shade kernel: 132 calls to select alone) -- and each call spills the caller's live
 * vector registers. Hot paths therefore use operators, which every OpenCL compiler turns
 * into single instructions: comparisons of vectors give -1 / 0 masks, and on vectors
 * `mask ? b : a` is select(a, b, mask), per component by the mask's sign bit (OpenCL C
 * 1.2, 6.3.i). The macros evaluate their arguments twice: pass plain values.
 */
#ifndef CLR_OPS_H
#define CLR_OPS_H

#define CLR_MIN(a, b) ((a) < (b) ? (a) : (b))
#define CLR_MAX(a, b) ((a) > (b) ? (a) : (b))
#define CLR_CLAMP(x, lo, hi) CLR_MIN(CLR_MAX(x, lo), hi)
#define CLR_ABS(x) ((x) < 0 ? -(x) : (x))

#endif
