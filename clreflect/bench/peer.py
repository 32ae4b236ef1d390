"""The llvmpipe peer: the same scene rendered by OpenGL 3.3 (moderngl, headless EGL, Mesa).

It renders what clreflect renders, the way clreflect renders it, so that the frame times
compare like with like: the same meshes (model space, transformed in the vertex shader),
textures (float32 linear texels, the same filter and wrap), lights and materials; per
frame, for every reflective object, six 90-degree cube faces from its capture centre with
the GL cube-face cameras and the object left out, shaded with lighting only; then the
main view with the same per-pixel shading formulas (eq. 2-7), the same lookup vector per
method (classic, paper, sphere, box, depth) and the same seam-free cube sampling, ported
from kernels/shade.cl and common/cubemap.h; then the sRGB encode of output.cl, glFinish
and a read-back of the 8-bit image.

Conventions are made to match: the faces are rendered into one 6s x s float atlas per
reflector, face f in columns [f s, (f + 1) s), GL framebuffer row r = the face's t row r
(the [row = t * s] layout of `clreflect.reference.cubemap`); the main image is flipped after
read-back so row 0 is the top; 2D textures are uploaded bottom row first so GL's t equals
the scene's v. Scenes with a static `[environment]` are refused (the peer draws no sky).

`mode="native"` renders the same frame the way an OpenGL user writes it instead: each
reflector's faces rendered straight into the faces of a GL_TEXTURE_CUBE_MAP (RGBA16F where the
depth method needs the stored distance, else RGBA8), sampled by the hardware's cube lookup
with GL_TEXTURE_CUBE_MAP_SEAMLESS, 8-bit material textures, and the method's lookup vector
computed in the fragment shader as above. Its images differ from clreflect's by the 8-bit
cube faces and textures and by GL's own seam filtering; the bench reports the agreement of
both modes and judges against the faster.

Needs the `peer` extra (moderngl) and an EGL-capable Mesa (Debian: libegl1, libegl-mesa0,
libgl1-mesa-dri); `PeerUnavailable` says which part is missing.
"""

from __future__ import annotations

import numpy as np

from ..host.layout import METHOD, cube_face_views
from ..scene.model import Scene, SceneError
from ..scene.probes import plan_probes

MAX_LIGHTS = 16
PEER_MODES = ("atlas", "native")
GL_FRAMEBUFFER = 0x8D40
GL_COLOR_ATTACHMENT0 = 0x8CE0
GL_TEXTURE_CUBE_MAP_POSITIVE_X = 0x8515
GL_TEXTURE_CUBE_MAP_SEAMLESS = 0x884F


class PeerUnavailable(RuntimeError):
    """No OpenGL 3.3 context could be made (moderngl missing, or no EGL/Mesa)."""


def create_context():
    """A headless OpenGL >= 3.3 context through EGL; PeerUnavailable if there is none."""
    try:
        import moderngl
    except ImportError as exc:
        raise PeerUnavailable(f"the llvmpipe peer needs moderngl (pip install 'clreflect[peer]'): {exc}") from None
    try:
        return moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as exc:  # glcontext raises plain Exceptions naming the missing library
        raise PeerUnavailable(
            f"no headless OpenGL 3.3 context through EGL (install Mesa's EGL: Debian "
            f"libegl1 libegl-mesa0 libgl1-mesa-dri): {exc}"
        ) from None


def unavailable(scene: Scene) -> str | None:
    """Why the peer cannot render `scene` here (moderngl missing, no headless GL context, a
    static environment, too many lights), or None when it can; checked before any work, by
    making and releasing a context."""
    if scene.environment is not None:
        return "scenes with a static [environment] are not supported"
    if len(scene.lights) > MAX_LIGHTS:
        return f"at most {MAX_LIGHTS} lights, got {len(scene.lights)}"
    try:
        create_context().release()
    except PeerUnavailable as exc:
        return str(exc)
    return None


VERTEX_SHADER = """
#version 330
uniform mat4 clip_from_world;
uniform mat4 world_from_model;
uniform mat3 normal_from_model;
in vec3 in_pos;
in vec3 in_nrm;
in vec2 in_uv;
out vec3 v_pos;
out vec3 v_nrm;
out vec2 v_uv;
void main() {
    vec4 p = world_from_model * vec4(in_pos, 1.0);
    v_pos = p.xyz;
    v_nrm = normalize(normal_from_model * in_nrm);  // as vertex.cl: unit per vertex
    v_uv = in_uv;
    gl_Position = clip_from_world * p;
}
"""

# shade.cl and common/cubemap.h in GLSL, line for line where the formulas matter; the cube
# lookups (CUBE_FUNCTIONS) by hand from the atlas, or in native mode by the GL cube map.
FRAGMENT_SHADER = """
#version 330
uniform vec3 eye;
uniform vec3 ambient;
uniform int num_lights;
uniform vec3 light_pos[MAX_LIGHTS];
uniform vec3 light_color[MAX_LIGHTS];
uniform vec3 base_color;
uniform float shininess;
uniform vec3 emissive;
uniform vec3 specular;
uniform int blinn;
uniform int two_sided;
uniform int has_color_tex;
uniform int has_emissive_tex;
uniform sampler2D color_tex;
uniform sampler2D emissive_tex;
uniform int method;          // -1: no reflection (cube faces, diffuse objects)
uniform float k;
uniform sampler2D cube_atlas;
uniform int cube_size;
uniform vec4 probe;          // xyz = B', w = h or the sphere radius
uniform vec3 box_min;
uniform vec3 box_max;
uniform mat3 view_rot;       // view_from_world rotation of the main camera (classic)
uniform int march_steps;
uniform int march_refine;
uniform int encode_srgb;     // 1: main view, 8-bit sRGB out; 0: cube face, (rgb, distance)
in vec3 v_pos;
in vec3 v_nrm;
in vec2 v_uv;
out vec4 frag;

CUBE_FUNCTIONS
float box_exit(vec3 b, vec3 r) {
    vec3 rs = mix(r, sign(r) * 1e-6, lessThan(abs(r), vec3(1e-6)));
    rs = mix(rs, vec3(1e-6), equal(rs, vec3(0.0)));
    vec3 plane = mix(box_min, box_max, greaterThan(rs, vec3(0.0)));
    vec3 t = (plane - b) / rs;
    return min(min(t.x, t.y), t.z);
}

float march_gap(vec3 d) { return length(d) - cube_nearest(d).w; }

vec3 lookup(vec3 b, vec3 n, vec3 r) {
    vec3 from_probe = b - probe.xyz;
    if (method == 0) {
        vec3 p_view = view_rot * (b - eye);
        vec3 n_view = view_rot * n;
        vec3 pv = normalize(p_view);
        vec3 r_view = pv - 2.0 * n_view * dot(pv, n_view);
        return transpose(view_rot) * r_view;
    }
    if (method == 1) return from_probe + r * probe.w;
    if (method == 2) {
        float bl = dot(r, from_probe);
        float disc = bl * bl - (dot(from_probe, from_probe) - probe.w * probe.w);
        return disc < 0.0 ? r : from_probe + r * (sqrt(disc) - bl);
    }
    float t_box = box_exit(b, r);
    if (method == 3) return t_box <= 0.0 ? r : from_probe + r * t_box;
    float t_end = 1.5 * max(t_box, 0.0);
    float t_prev = 0.0, g_prev = march_gap(from_probe);
    for (int i = 1; i <= march_steps; ++i) {
        float t = t_end * float(i) / float(march_steps);
        float g = march_gap(from_probe + r * t);
        if (g >= 0.0 && g_prev < 0.0) {
            float t_lo = t_prev, g_lo = g_prev, t_hi = t, g_hi = g;
            for (int j = 0; j < march_refine; ++j) {
                float t_mid = t_lo + (t_hi - t_lo) * (g_lo / (g_lo - g_hi));
                float g_mid = march_gap(from_probe + r * t_mid);
                if (g_mid < 0.0) { t_lo = t_mid; g_lo = g_mid; } else { t_hi = t_mid; g_hi = g_mid; }
            }
            return from_probe + r * (abs(g_lo) < abs(g_hi) ? t_lo : t_hi);
        }
        t_prev = t;
        g_prev = g;
    }
    return t_box > 0.0 ? from_probe + r * t_box : r;
}

void main() {
    vec3 p = v_pos;
    vec3 n = normalize(v_nrm);
    vec3 v = normalize(eye - p);
    if (two_sided == 1 && !gl_FrontFacing) n = -n;
    vec3 base = base_color;
    if (has_color_tex == 1) base *= texture(color_tex, v_uv).rgb;
    vec3 emit = has_emissive_tex == 1 ? texture(emissive_tex, v_uv).rgb : emissive;
    vec3 sum = base * ambient;
    for (int i = 0; i < num_lights; ++i) {
        vec3 l = normalize(light_pos[i] - p);
        float ndl = dot(n, l);
        if (ndl <= 0.0) continue;
        float cos_spec = blinn == 1 ? dot(n, normalize(l + v)) : dot(reflect(-v, n), l);
        sum += light_color[i] * (base * ndl + specular * pow(max(cos_spec, 0.0), shininess));
    }
    vec3 color = max(emit, sum);
    if (method >= 0) {
        vec3 r = reflect(-v, n);
        color = color * (1.0 - k) + sample_reflection(lookup(p, n, r)).rgb * k;
    }
    if (encode_srgb == 1) {
        vec3 c = clamp(color, 0.0, 1.0);
        vec3 curve = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
        frag = vec4(mix(curve, 12.92 * c, lessThan(c, vec3(0.0031308))), 1.0);
    } else {
        frag = vec4(color, length(p - eye));
    }
}
"""


ATLAS_CUBE_FUNCTIONS = """int cube_face_st(vec3 d, out float s, out float t) {
    float ax = abs(d.x), ay = abs(d.y), az = abs(d.z);
    int face; float sc, tc, ma;
    if (ax >= ay && ax >= az) { face = d.x >= 0.0 ? 0 : 1; sc = d.x >= 0.0 ? -d.z : d.z; tc = -d.y; ma = ax; }
    else if (ay >= az) { face = d.y >= 0.0 ? 2 : 3; sc = d.x; tc = d.y >= 0.0 ? d.z : -d.z; ma = ay; }
    else { face = d.z >= 0.0 ? 4 : 5; sc = d.z >= 0.0 ? d.x : -d.x; tc = -d.y; ma = az; }
    float inv = ma > 1e-30 ? 0.5 / ma : 0.0;
    s = sc * inv + 0.5;
    t = tc * inv + 0.5;
    return face;
}

vec3 cube_face_dir(int face, float sc, float tc) {
    if (face == 0) return vec3(1.0, -tc, -sc);
    if (face == 1) return vec3(-1.0, -tc, sc);
    if (face == 2) return vec3(sc, 1.0, tc);
    if (face == 3) return vec3(sc, -1.0, -tc);
    if (face == 4) return vec3(sc, -tc, 1.0);
    return vec3(-sc, -tc, -1.0);
}

vec4 texel(int face, int col, int row) {
    return texelFetch(cube_atlas, ivec2(face * cube_size + clamp(col, 0, cube_size - 1),
                                        clamp(row, 0, cube_size - 1)), 0);
}

vec4 texel_across(int face, int col, int row) {
    if (col >= 0 && col < cube_size && row >= 0 && row < cube_size) return texel(face, col, row);
    float inv = 2.0 / float(cube_size);
    vec3 d = cube_face_dir(face, (float(col) + 0.5) * inv - 1.0, (float(row) + 0.5) * inv - 1.0);
    float s, t;
    int f = cube_face_st(d, s, t);
    return texel(f, int(floor(s * float(cube_size))), int(floor(t * float(cube_size))));
}

vec4 cube_nearest(vec3 d) {
    float s, t;
    int face = cube_face_st(d, s, t);
    return texel(face, int(floor(s * float(cube_size))), int(floor(t * float(cube_size))));
}

vec4 cube_bilinear(vec3 d) {
    float s, t;
    int face = cube_face_st(d, s, t);
    float x = s * float(cube_size) - 0.5, y = t * float(cube_size) - 0.5;
    float fx0 = floor(x), fy0 = floor(y), fx = x - fx0, fy = y - fy0;
    int x0 = int(fx0), y0 = int(fy0);
    vec4 c00 = texel_across(face, x0, y0), c10 = texel_across(face, x0 + 1, y0);
    vec4 c01 = texel_across(face, x0, y0 + 1), c11 = texel_across(face, x0 + 1, y0 + 1);
    bool ox0 = x0 < 0, ox1 = x0 + 1 >= cube_size, oy0 = y0 < 0, oy1 = y0 + 1 >= cube_size;
    if (ox0 && oy0) c00 = (c10 + c01 + c11) / 3.0;
    else if (ox1 && oy0) c10 = (c00 + c01 + c11) / 3.0;
    else if (ox0 && oy1) c01 = (c00 + c10 + c11) / 3.0;
    else if (ox1 && oy1) c11 = (c00 + c10 + c01) / 3.0;
    return (c00 * (1.0 - fx) + c10 * fx) * (1.0 - fy) + (c01 * (1.0 - fx) + c11 * fx) * fy;
}

vec4 sample_reflection(vec3 d) {
    return CUBE_SAMPLE(d);
}

"""

# A GL user's cube map: the hardware's face selection and seamless bilinear filter.
NATIVE_CUBE_FUNCTIONS = """
uniform samplerCube cube_map;
vec4 cube_nearest(vec3 d) { return texture(cube_map, d); }
vec4 sample_reflection(vec3 d) { return texture(cube_map, d); }
"""


def _gl_function(name: str, *argtypes):
    """A GL entry point moderngl does not wrap, through EGL (the peer's context is EGL's)."""
    import ctypes

    egl = ctypes.CDLL("libEGL.so.1")
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    address = egl.eglGetProcAddress(name.encode())
    if not address:
        raise PeerUnavailable(f"the native peer needs {name}, which EGL does not provide")
    return ctypes.CFUNCTYPE(None, *argtypes)(address)


def _mat4(m) -> bytes:
    """A row-major (4, 4) matrix as GL's column-major float32 bytes."""
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()


class GLPeer:
    """Renders one scene per `render()` call with OpenGL on llvmpipe, the clreflect way.

    Parameters
    ----------
    scene : the Scene (no static environment).
    cube_filter, march_steps, march_refine : as RenderSettings (the same reflection sampling).
    ctx : a moderngl context to reuse; None creates a headless EGL one.
    mode : "atlas" (clreflect's sampling, by hand from a float atlas) or "native" (a GL cube
        map rendered into face by face, seamless hardware filtering; the module docstring).
    """

    def __init__(
        self,
        scene: Scene,
        cube_filter: str = "bilinear",
        march_steps: int = 32,
        march_refine: int = 4,
        ctx=None,
        mode: str = "atlas",
    ):
        if mode not in PEER_MODES:
            raise SceneError(f"peer: mode must be one of {', '.join(PEER_MODES)}, got {mode!r}")
        if scene.environment is not None:
            raise SceneError("peer: scenes with a static [environment] are not supported")
        if len(scene.lights) > MAX_LIGHTS:
            raise SceneError(f"peer: at most {MAX_LIGHTS} lights, got {len(scene.lights)}")
        # The context first: without moderngl it raises PeerUnavailable, not ImportError.
        self.ctx = ctx if ctx is not None else create_context()
        self.scene = scene
        self.mode = mode
        sample = "cube_nearest" if cube_filter == "nearest" else "cube_bilinear"
        cube_functions = NATIVE_CUBE_FUNCTIONS if mode == "native" else ATLAS_CUBE_FUNCTIONS
        source = (
            FRAGMENT_SHADER.replace("CUBE_FUNCTIONS", cube_functions)
            .replace("MAX_LIGHTS", str(MAX_LIGHTS))
            .replace("CUBE_SAMPLE", sample)
        )
        if mode == "native":
            # A program per kind of material, as a GL user compiles them: lit only (every
            # non-reflective object, and every object in the cube faces), and per reflection
            # method one with that method's lookup as a constant (no runtime branch on it).
            keys = [-1] + sorted({METHOD[q.method] for q in plan_probes(scene)})
            self.programs = {
                key: self.ctx.program(
                    vertex_shader=VERTEX_SHADER,
                    fragment_shader=source.replace("uniform int method;", f"const int method = {key};"),
                )
                for key in keys
            }
        else:
            self.programs = {None: self.ctx.program(vertex_shader=VERTEX_SHADER, fragment_shader=source)}
        # Uniforms of the frame (eye, cameras, encoding), applied to each program before it draws.
        self._frame_uniforms = {}
        for program in self.programs.values():
            self.prog = program
            self._init_uniforms(scene, march_steps, march_refine)
        self._setup_scene(scene, cube_filter)

    def _init_uniforms(self, scene, march_steps, march_refine):
        """The uniforms that stay for the scene, on the current program."""
        self._set("march_steps", march_steps)
        self._set("march_refine", march_refine)
        self._set("ambient", tuple(scene.ambient))
        self._set("num_lights", len(scene.lights))
        # GL writes whole uniform arrays: pad to MAX_LIGHTS (num_lights bounds the loop).
        lights = np.zeros((2, MAX_LIGHTS, 3), np.float32)
        for i, light in enumerate(scene.lights):
            lights[:, i] = light.position, light.color
        self._write("light_pos", lights[0])
        self._write("light_color", lights[1])
        for unit, name in enumerate(("color_tex", "emissive_tex", "cube_atlas", "cube_map")):
            self._set(name, unit)

    def _setup_scene(self, scene, cube_filter):
        """Textures, meshes, the cube maps' render targets and the main view's framebuffer."""
        import moderngl

        self.textures = {}
        self.objects = [self._object(obj) for obj in scene.objects]
        self.probes = plan_probes(scene)
        self.atlases = []
        if self.mode == "native":
            import ctypes

            self._attach_face = _gl_function(
                "glFramebufferTexture2D", ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.c_int
            )
            self.ctx.enable_direct(GL_TEXTURE_CUBE_MAP_SEAMLESS)
        for probe in self.probes:
            s = probe.cube_size
            if self.mode == "native":
                # The stored distance only where the depth method marches through it.
                color = self.ctx.texture_cube((s, s), 4, dtype="f2" if probe.method == "depth" else "f1")
                color.filter = (
                    (moderngl.NEAREST, moderngl.NEAREST)
                    if cube_filter == "nearest"
                    else (moderngl.LINEAR, moderngl.LINEAR)
                )
                # The framebuffer's own colour texture is replaced by each face before drawing it.
                face = self.ctx.texture((s, s), 4, dtype="f1")
                fbo = self.ctx.framebuffer([face], self.ctx.depth_renderbuffer((s, s)))
            else:
                color = self.ctx.texture((6 * s, s), 4, dtype="f4")
                color.filter = (moderngl.NEAREST, moderngl.NEAREST)
                fbo = self.ctx.framebuffer([color], self.ctx.depth_renderbuffer((6 * s, s)))
            self.atlases.append((probe, color, fbo, cube_face_views(probe, probe.object_index)))
        cam = scene.camera
        self.main_fbo = self.ctx.framebuffer(
            [self.ctx.renderbuffer((cam.width, cam.height), 4, dtype="f1")],
            self.ctx.depth_renderbuffer((cam.width, cam.height)),
        )
        self.last_srgb = None

    def _set(self, name, value):
        # The GLSL compiler drops uniforms a variant does not use: setting them is a no-op.
        if name in self.prog:
            self.prog[name].value = value

    def _write(self, name, data: bytes | np.ndarray):
        if name in self.prog:
            self.prog[name].write(data if isinstance(data, bytes) else np.ascontiguousarray(data).tobytes())

    def _frame(self, name, value):
        """A uniform of the frame: written to each program before its next draw."""
        self._frame_uniforms[name] = value

    def _use(self, key):
        """Makes program `key` current, with the frame's uniforms."""
        self.prog = self.programs[key]
        for name, value in self._frame_uniforms.items():
            if isinstance(value, bytes):
                self._write(name, value)
            else:
                self._set(name, value)

    def _texture(self, tex):
        """The GL texture of a scene Texture, bottom row first: float32 linear texels, or in
        native mode 8-bit ones (as the image files hold them)."""
        import moderngl

        if id(tex) not in self.textures:
            h, w, _ = tex.texels.shape
            texels = np.ascontiguousarray(tex.texels[::-1], np.float32)
            if self.mode == "native":
                levels = np.clip(np.rint(texels * 255.0), 0, 255).astype(np.uint8)
                gl_tex = self.ctx.texture((w, h), 3, levels.tobytes(), dtype="f1", alignment=1)
            else:
                gl_tex = self.ctx.texture((w, h), 3, texels.tobytes(), dtype="f4")
            gl_tex.filter = (
                (moderngl.NEAREST, moderngl.NEAREST) if tex.filter == "nearest" else (moderngl.LINEAR, moderngl.LINEAR)
            )
            gl_tex.repeat_x = gl_tex.repeat_y = tex.wrap == "repeat"
            self.textures[id(tex)] = gl_tex
        return self.textures[id(tex)]

    def _object(self, obj) -> dict:
        m = obj.mesh
        data = np.concatenate([m.positions, m.normals, m.uvs], axis=1).astype(np.float32)
        vbo = self.ctx.buffer(data.tobytes())
        ibo = self.ctx.buffer(np.ascontiguousarray(obj.world_faces(), np.uint32).tobytes())
        vaos = {
            key: self.ctx.vertex_array(prog, [(vbo, "3f 3f 2f", "in_pos", "in_nrm", "in_uv")], ibo)
            for key, prog in self.programs.items()
        }
        world = obj.world_from_model
        mat = obj.material
        return {
            "vaos": vaos,
            "world": _mat4(world),
            "normal": np.ascontiguousarray(obj.normal_from_model.T.astype(np.float32)).tobytes(),
            "material": mat,
            "color_tex": self._texture(mat.color_texture) if mat.color_texture else None,
            "emissive_tex": self._texture(mat.emissive_texture) if mat.emissive_texture else None,
        }

    def _draw(self, index: int, reflect: bool):
        """Draws object `index` with its material (and its cube map when `reflect`)."""
        import moderngl

        o = self.objects[index]
        mat = o["material"]
        reflective = reflect and mat.reflectivity > 0
        if reflective:
            probe, atlas = next((p, a) for p, a, _, _ in self.atlases if p.object_index == index)
        program = None if self.mode != "native" else (METHOD[probe.method] if reflective else -1)
        self._use(program)
        self._write("world_from_model", o["world"])
        # normal_from_model (the scaled inverse-transpose N): GL reads the row-major bytes of N^T as N.
        self._write("normal_from_model", o["normal"])
        self._set("base_color", tuple(mat.color))
        self._set("shininess", float(mat.shininess))
        self._set("emissive", tuple(mat.emissive))
        self._set("specular", tuple(mat.specular))
        self._set("blinn", int(mat.specular_model == "blinn"))
        self._set("two_sided", int(mat.cull == "none"))
        for unit, key in ((0, "color_tex"), (1, "emissive_tex")):
            self._set(f"has_{key}", int(o[key] is not None))
            if o[key] is not None:
                o[key].use(unit)
        method = -1
        if reflective:
            method = METHOD[probe.method]
            atlas.use(3 if self.mode == "native" else 2)
            self._set("k", float(mat.reflectivity))
            self._set("cube_size", probe.cube_size)
            self._set(
                "probe",
                (*map(float, probe.center), float(probe.radius if probe.method == "sphere" else probe.distance)),
            )
            self._set("box_min", tuple(map(float, probe.box_min)))
            self._set("box_max", tuple(map(float, probe.box_max)))
        self._set("method", method)
        if mat.cull == "none":
            self.ctx.disable(moderngl.CULL_FACE)
        else:
            self.ctx.enable(moderngl.CULL_FACE)
        o["vaos"][program].render(moderngl.TRIANGLES)

    def render(self) -> np.ndarray:
        """One frame: the cube faces, the main view, glFinish, read-back.

        Returns
        -------
        (H, W, 3) uint8 sRGB image, row 0 at the top (also kept as `last_srgb`).
        """
        import moderngl

        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.front_face = "ccw"
        ctx.cull_face = "back"
        self._frame("encode_srgb", 0)
        for probe, color, fbo, views in self.atlases:
            fbo.use()
            native = self.mode == "native"
            if not native:
                # Empty texels hold (0, 0, 0, far), as the shade stage writes them.
                fbo.clear(0.0, 0.0, 0.0, float(probe.far), depth=1.0)
            self._frame("eye", tuple(map(float, probe.center)))
            s = probe.cube_size
            for face, view in enumerate(views):
                if native:
                    self._attach_face(
                        GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_CUBE_MAP_POSITIVE_X + face, color.glo, 0
                    )
                    fbo.viewport = (0, 0, s, s)
                    fbo.clear(0.0, 0.0, 0.0, float(probe.far), depth=1.0)
                else:
                    fbo.viewport = (face * s, 0, s, s)
                self._frame("clip_from_world", _mat4(view.clip_from_world))
                for i in range(len(self.objects)):
                    if i != probe.object_index:
                        self._draw(i, reflect=False)
        cam = self.scene.camera
        self.main_fbo.use()
        self.main_fbo.viewport = (0, 0, cam.width, cam.height)
        self.main_fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        self._frame("encode_srgb", 1)
        self._frame("eye", tuple(map(float, cam.position)))
        self._frame("clip_from_world", _mat4(cam.clip_from_world))
        self._frame("view_rot", np.ascontiguousarray(cam.view_from_world[:3, :3].T, np.float32).tobytes())
        for i in range(len(self.objects)):
            self._draw(i, reflect=True)
        ctx.finish()
        data = self.main_fbo.read(components=3, alignment=1)
        self.last_srgb = np.frombuffer(data, np.uint8).reshape(cam.height, cam.width, 3)[::-1].copy()
        return self.last_srgb

    def describe(self) -> dict:
        """The GL implementation's names, for benchmark reports."""
        info = self.ctx.info
        return {
            "renderer": info["GL_RENDERER"],
            "gl_version": info["GL_VERSION"],
            "vendor": info["GL_VENDOR"],
            "mode": self.mode,
        }
