/* A global pointer without restrict: the compiler must assume in and out alias. */
__kernel __attribute__((reqd_work_group_size(64, 1, 1)))
void copy(__global const float4 *restrict in,
          __global float4 *out, // LINT: restrict
          int n)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    out[i] = in[i];
}
