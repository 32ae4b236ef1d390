/* scan.h: an exclusive prefix sum of a count array by one work-group, without atomics.
 *
 * The stages that compact or scatter (bvh.cl's radix sort, reflect.cl's ray list) count per
 * block first, then turn the counts into where each block's items go: offsets[i] = the sum of
 * counts[0, i), offsets[n] = the total. One work-group of CLR_WG_SCAN work-items: each sums a
 * run of consecutive counts (at most CLR_SCAN_RUN of them, so n <= CLR_WG_SCAN x CLR_SCAN_RUN,
 * which the host checks), the runs' sums are scanned in local memory (Hillis and Steele,
 * log2(CLR_WG_SCAN) steps), then each work-item writes its run's offsets.
 * Knobs: CLR_WG_SCAN (256, a power of two), CLR_SCAN_RUN (4096).
 */
#ifndef CLR_SCAN_H
#define CLR_SCAN_H

#ifndef CLR_WG_SCAN
#define CLR_WG_SCAN 256
#endif
#ifndef CLR_SCAN_RUN
#define CLR_SCAN_RUN 4096
#endif

/* For a kernel of reqd_work_group_size(CLR_WG_SCAN) launched as one group; `sums` holds
 * 2 CLR_WG_SCAN ints (the scan's two halves swap each step). Returns the total to every
 * work-item. */
static inline int scan_counts(__global const int *restrict counts, __global int *restrict offsets, int n,
                               __local int *sums)
{
    int item = get_local_id(0);
    /* Runs of ceil(n / CLR_WG_SCAN) counts: shifts, CLR_WG_SCAN being a power of two. */
    int run = (n + CLR_WG_SCAN - 1) / CLR_WG_SCAN;
    int first = item * run;
    int total = 0;
    for (int k = 0; k < CLR_SCAN_RUN; ++k) {
        if (k >= run || first + k >= n)
            break;
        total += counts[first + k];
    }
    sums[item] = total;
    barrier(CLK_LOCAL_MEM_FENCE);
    int from = 0;
    for (int step = 1; step < CLR_WG_SCAN; step <<= 1) {
        int to = CLR_WG_SCAN - from;
        sums[to + item] = sums[from + item] + (item >= step ? sums[from + item - step] : 0);
        from = to;
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    /* sums[from + item] is the inclusive sum up to this run: its start is that less its own. */
    int offset = sums[from + item] - total;
    for (int k = 0; k < CLR_SCAN_RUN; ++k) {
        if (k >= run || first + k >= n)
            break;
        int count = counts[first + k];
        offsets[first + k] = offset;
        offset += count;
    }
    if (item == CLR_WG_SCAN - 1)
        offsets[n] = sums[from + item];
    return sums[from + CLR_WG_SCAN - 1];
}

#endif
