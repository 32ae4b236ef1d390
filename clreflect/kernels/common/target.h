/* target.h: the only instructions of one target family, behind macros the host sets from the
 * device's profile (clreflect/host/fitted.py, `target_options`). Every `__builtin_*` of the
 * kernels is here (kernel_lint's rule `builtin`); without the macros everything below compiles
 * to nothing or to the portable path, as on an FPGA or GPU compiler.
 *
 *   CLR_PREFETCH_AHEAD   N > 0: stages that write long streams prefetch what the work-item N
 *                        on will touch (clang's __builtin_prefetch: prefetchw / prefetcht0 on
 *                        a CPU); the host sets it on PoCL's CPU device. Stores that miss in
 *                        cache hold up the store buffer, which the hardware prefetchers did
 *                        not prevent (docs/performance.md, rows 68-70).
 *   CLR_ESTIMATES        0: none; 1: AVX's 12-bit reciprocal square root (vrsqrtps);
 *                        2: AVX-512's 14-bit reciprocal and reciprocal square root
 *                        (vrcp14ps, vrsqrt14ps, with VL at 4 and 8 lanes) and the conversion
 *                        that rounds down; both: floor in one rounding instruction (vroundps)
 *                        at 4 and 8 lanes (and at 16 on AVX as two halves). The host sets them where PoCL compiles for a CPU
 *                        with those extensions; where the compiler does not target them after
 *                        all (its own macros), the portable path is taken.
 *                        At either level >= 1 also the lane permutes of lanes.h's
 *                        lanes_lookup: AVX2's vpermps at 8 lanes (16 lanes as two halves),
 *                        AVX-512F's at 16, AVX's vpermilvarps at 4, where the compiler
 *                        targets those extensions (docs/performance.md, row 130).
 *   CLR_PRIVATE_PER_ITEM 1: the compiler keeps a copy of every private array per work-item of
 *                        the group (PoCL's CPU device; the host sets it there). Then
 *                        CLR_OUT_OF_LINE keeps a function as a call (noinline); else it is
 *                        nothing, as FPGA and GPU compilers inline every function. PoCL gives every private array of
 *                        a kernel function one copy per work-item of the group, so that a
 *                        rarely taken path's arrays and vectors, inlined, grow every work-
 *                        item's frame; out of line they live in the callee's frame, once
 *                        (docs/performance.md, row 178). Lane vectors passed to such a
 *                        function must be at most the native width (no ABI warnings).
 *
 * The estimates are written per width (4, 8, 16 floats) as macros, so that no vector wider
 * than the hardware's crosses a function call. Macros evaluate their argument more than once:
 * pass plain values.
 */
#ifndef CLR_TARGET_H
#define CLR_TARGET_H

#ifndef CLR_PREFETCH_AHEAD
#define CLR_PREFETCH_AHEAD 0
#endif
#ifndef CLR_ESTIMATES
#define CLR_ESTIMATES 0
#endif

#if CLR_PREFETCH_AHEAD > 0
#define CLR_PREFETCH_READ(p) __builtin_prefetch((p), 0)
#define CLR_PREFETCH_WRITE(p) __builtin_prefetch((p), 1)
#else
#define CLR_PREFETCH_READ(p) ((void)0)
#define CLR_PREFETCH_WRITE(p) ((void)0)
#endif

#ifndef CLR_PRIVATE_PER_ITEM
#define CLR_PRIVATE_PER_ITEM 0
#endif
#if CLR_PRIVATE_PER_ITEM
#define CLR_OUT_OF_LINE __attribute__((noinline))
#else
#define CLR_OUT_OF_LINE
#endif

#if CLR_ESTIMATES < 0 || CLR_ESTIMATES > 2
#error "CLR_ESTIMATES must be 0, 1 or 2"
#endif

#if CLR_ESTIMATES == 2 && defined(__AVX512F__) && defined(__AVX512VL__)
#define CLR_RSQRT_ESTIMATE16(x) __builtin_ia32_rsqrt14ps512_mask((x), (float16)(0.0f), (ushort)0xffff)
#define CLR_RSQRT_ESTIMATE8(x) __builtin_ia32_rsqrt14ps256_mask((x), (float8)(0.0f), (uchar)0xff)
#define CLR_RSQRT_ESTIMATE4(x) __builtin_ia32_rsqrt14ps128_mask((x), (float4)(0.0f), (uchar)0xf)
#define CLR_RECIP_ESTIMATE16(x) __builtin_ia32_rcp14ps512_mask((x), (float16)(0.0f), (ushort)0xffff)
#define CLR_RECIP_ESTIMATE8(x) __builtin_ia32_rcp14ps256_mask((x), (float8)(0.0f), (uchar)0xff)
#define CLR_RECIP_ESTIMATE4(x) __builtin_ia32_rcp14ps128_mask((x), (float4)(0.0f), (uchar)0xf)
/* floor as an int in one conversion rounding towards -inf ({rd-sae}); 16 lanes only, the
 * instruction has no VL form with a rounding mode. */
#define CLR_FLOOR_INT16(x) __builtin_ia32_cvtps2dq512_mask((x), (int16)(0), (ushort)0xffff, 0x09)
/* Newton steps after the estimate that reach float precision (measured: tests/kernels/test_lanes.py). */
#define CLR_RSQRT_STEPS 1
#define CLR_FLOOR8(x) __builtin_ia32_roundps256((x), 0x09)
#define CLR_FLOOR4(x) __builtin_ia32_roundps((x), 0x09)
#elif CLR_ESTIMATES >= 1 && defined(__AVX__)
#define CLR_RSQRT_ESTIMATE8(x) __builtin_ia32_rsqrtps256(x)
#define CLR_RSQRT_ESTIMATE4(x) __builtin_ia32_rsqrtps(x)
#define CLR_RSQRT_ESTIMATE16(x) ((float16)(__builtin_ia32_rsqrtps256((x).lo), __builtin_ia32_rsqrtps256((x).hi)))
#define CLR_RSQRT_STEPS 2
/* Rounding towards -inf without the precision exception (imm 0x09). */
#define CLR_FLOOR8(x) __builtin_ia32_roundps256((x), 0x09)
#define CLR_FLOOR4(x) __builtin_ia32_roundps((x), 0x09)
#define CLR_FLOOR16(x) ((float16)(__builtin_ia32_roundps256((x).lo, 0x09), __builtin_ia32_roundps256((x).hi, 0x09)))
#endif

/* Lane l of the result: lane i[l] of t (the instructions read the low 3, 4 or 2 bits of each
 * index). A vector built from t's elements at lane indices, the portable form, becomes one of
 * these only where the compiler extracts the indices in the lookup's own basic block: the
 * texture sampler's runs, which test whether a second run part is needed, had most of their
 * lookups go through the stack instead (~25 instructions each). */
#if CLR_ESTIMATES >= 1 && defined(__AVX512F__)
#define CLR_PERMUTE16(t, i) __builtin_ia32_permvarsf512((t), (i))
#endif
#if CLR_ESTIMATES >= 1 && defined(__AVX2__)
#define CLR_PERMUTE8(t, i) __builtin_ia32_permvarsf256((t), (i))
#endif
#if CLR_ESTIMATES >= 1 && defined(__AVX__)
#define CLR_PERMUTE4(t, i) __builtin_ia32_vpermilvarps((t), (i))
#endif

#endif
