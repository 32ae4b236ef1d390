/* A 3-element vector in a global buffer (12-byte elements, 16-byte aligned: layout trap). */
__kernel __attribute__((reqd_work_group_size(64, 1, 1)))
void offset(__global float3 *restrict points, int n) // LINT: vec3
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    points[i] += (float3)(1.0f, 0.0f, 0.0f); // LINT: vec3
}
