/* Uses double precision: the lint rejects it everywhere, clang without cl_khr_fp64. */
__kernel __attribute__((reqd_work_group_size(64, 1, 1)))
void scale(__global const float *restrict in, __global float *restrict out, int n)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    double x = (double)in[i] * 2.0f; // LINT: double  CLANG: fpga
    out[i] = (float)x;
}
