/* Reads an image through a sampler: not available on the FPGA flows (buffers only). */
__constant sampler_t nearest = CLK_NORMALIZED_COORDS_FALSE | CLK_ADDRESS_CLAMP | CLK_FILTER_NEAREST; // LINT: image-type

__kernel __attribute__((reqd_work_group_size(8, 8, 1)))
void fetch(__read_only image2d_t src, // LINT: image-type
           __global float4 *restrict out, int width, int height)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height)
        return;
    out[y * width + x] = read_imagef(src, nearest, (int2)(x, y)); // LINT: image-type
}
