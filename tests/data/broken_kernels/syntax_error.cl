/* A missing semicolon: every clang mode must reject it and name this line. */
__kernel __attribute__((reqd_work_group_size(64, 1, 1)))
void fill(__global float *restrict out, float value, int n)
{
    int i = get_global_id(0) // CLANG: default fpga
    if (i >= n)
        return;
    out[i] = value;
}
