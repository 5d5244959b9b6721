// Linear-blend skinning: 21 bone matrices (global transform x inverse bind) per fighter.
#define MAX_BONES 21
uniform mat4 u_bones[MAX_BONES];

mat4 skin_matrix(uvec4 joints, vec4 weights) {
    return weights.x * u_bones[joints.x] + weights.y * u_bones[joints.y]
         + weights.z * u_bones[joints.z] + weights.w * u_bones[joints.w];
}
