#!/usr/bin/env python3
"""Writes the wet, seismic and bolted variants of the planar and wedge slope examples, each
with an .expect.json whose factor of safety comes from the limit-equilibrium formula
(Hoek & Bray, Rock Slope Engineering: the planar slope with a tension crack, and the wedge in
vector form: the normal reactions of the two planes balance the applied force's part normal
to the line of intersection). Run from the repository root: python3 examples/make_load_examples.py
"""
import json
import math

G, RHO, GW = 9.81, 2600.0, 9810.0


def unit(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v]


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def add(*vs):
    return [sum(c) for c in zip(*vs)]


def scale(v, s):
    return [c * s for c in v]


def up_normal(dip, dd):
    d, a = math.radians(dip), math.radians(dd)
    return [math.sin(a) * math.sin(d), math.cos(a) * math.sin(d), math.cos(d)]


def write(name, scene, expect):
    with open(f"examples/{name}.json", "w") as f:
        json.dump(scene, f, indent=1)
    with open(f"examples/{name}.expect.json", "w") as f:
        json.dump(expect, f, indent=1)


# --- The planar slope: Hoek-Bray's 60 m example -------------------------------------------
H, PF, PP = 60.0, math.radians(50), math.radians(35)
Z = H * (1 - math.sqrt(math.tan(PP) / math.tan(PF)))
X_TOE, WIDTH = 120.0, 10.0
X_CREST = X_TOE - H / math.tan(PF)
X_CRACK = X_TOE - (H - Z) / math.tan(PP)
C = 10.0 * 1000.0 * G
TAN = math.tan(math.radians(35))


def planar(label, water, alpha, bolt):
    """Scene and Hoek-Bray factor (per unit width) of the 60 m slope."""
    w = 0.5 * RHO * G * H * H * ((1 - (Z / H) ** 2) / math.tan(PP) - 1 / math.tan(PF))
    a = (H - Z) / math.sin(PP)
    zw = Z if water else 0.0
    u, v = 0.5 * GW * zw * a, 0.5 * GW * zw * zw
    # Bolt: T per metre of width, plunging psi_t below horizontal into the slope (-x).
    t, psi_t = (bolt / WIDTH, math.radians(15)) if bolt else (0.0, 0.0)
    normal = w * (math.cos(PP) - alpha * math.sin(PP)) - u - v * math.sin(PP) + t * math.sin(psi_t + PP)
    drive = w * (math.sin(PP) + alpha * math.cos(PP)) + v * math.cos(PP) - t * math.cos(psi_t + PP)
    fs = (C * a + normal * TAN) / drive
    joint = lambda phi, c: {"kn": 1e10, "ks": 5e9, "friction_deg": phi, "cohesion": c}
    intact = dict(joint(45.0, 1e7), tensile_strength=1e7, drained=True)
    loads = {}
    if water:
        loads["water"] = {"unit_weight": GW, "profile": [[X_CRACK, H - Z + zw], [X_TOE, 0.0]]}
    if alpha:
        loads["seismic"] = {"horizontal": alpha}
    if bolt:
        # One bolt at the middle of the block's width, from the face into the rock behind
        # the crack (the fixed block), plunging 15 degrees into the slope.
        head = [X_CREST + 0.5 * (X_TOE - X_CREST), WIDTH / 2, 0.5 * H]
        e = [-math.cos(psi_t), 0.0, -math.sin(psi_t)]
        anchor = add(head, scale(e, 45.0))
        loads["bolts"] = [{"id": "B1", "head": head, "anchor": anchor, "stiffness": 1e9,
                           "capacity": bolt, "pretension": bolt}]
    scene = {
        "version": 1, "label": label, "gravity": [0, 0, -G],
        "materials": {"rock": {"density": RHO}},
        "joints": {"bedding": joint(35.0, C), "crack": joint(0.0, 0.0), "intact": intact},
        "slope": {
            "domain": {"min": [0, 0, -20], "max": [160, WIDTH, H]},
            "surface": [[0, H], [X_CREST, H], [X_TOE, 0], [160, 0]],
            "material": "rock",
            "planes": [
                {"dip_deg": 35, "dip_direction_deg": 90, "through": [X_TOE, 5, 0], "joint": "bedding"},
                {"dip_deg": 90, "dip_direction_deg": 90, "through": [X_CRACK, 5, H], "joint": "crack"},
            ],
            "fixed": {"bottom": True, "back": True, "sides": False},
            "intact": "intact",
        },
        "contacts": {"joint": "intact"},
        "control": {"duration": 5.0, "record_every": 50, "analysis": "fos",
                    "damping": {"contact": 0.3}, "fos": {"tolerance": 0.01}},
    }
    if loads:
        scene["loads"] = loads
    return scene, fs


NOTE_PLANAR = ("Hoek-Bray planar slope (H 60 m, face 50, plane 35, tension crack at the critical depth "
               "z = H(1 - sqrt(cot 50 tan 35)) = 14.01 m, c 10 t/m2, phi 35, unit weights 2.6 and 1.0 t/m3): "
               "FS = (cA + (W(cos p - a sin p) - U - V sin p + T sin(t + p)) tan phi) / "
               "(W(sin p + a cos p) + V cos p - T cos(t + p)), W = 1/2 g_r H^2((1 - (z/H)^2) cot p - cot f), "
               "A = (H - z)/sin p, U = 1/2 g_w z_w A, V = 1/2 g_w z_w^2")
for name, label, water, alpha, bolt in [
    ("planar-slope-wet", "Hoek-Bray 60 m planar slope, tension crack full of water", True, 0.0, 0.0),
    ("planar-slope-seismic", "Hoek-Bray 60 m planar slope, dry, seismic coefficient 0.08", False, 0.08, 0.0),
    ("planar-slope-bolted", "Hoek-Bray 60 m planar slope, crack full of water, one 2 MN anchor per 10 m",
     True, 0.0, 2.0e7),
]:
    scene, fs = planar(label, water, alpha, bolt)
    write(name, scene, {"fos": fs, "fos_tolerance": 0.02, "note": NOTE_PLANAR})
    print(name, fs)


# --- The wedge: the 3DEC wedge of wedge-slope.json -----------------------------------------
base = json.load(open("examples/wedge-slope.json"))
UA, UB = up_normal(40, 130), up_normal(60, 220)
P = base["slope"]["planes"][0]["through"]


def wedge_vertices():
    """The tetrahedron cut from the slope by the top (z 40), the face (the profile's segment
    from (20, 40) to (30, 10): dip atan(30/10) = 71.57, toward 160) and the two planes: the
    corners on each plane."""
    az = math.radians(160)
    x_axis = [math.sin(az), math.cos(az), 0.0]
    crest = scale(x_axis, 20.0)
    crest[2] = 40.0
    uf = up_normal(math.degrees(math.atan2(30.0, 10.0)), 160)
    planes = {"top": ([0, 0, 1], 40.0), "face": (uf, dot(uf, crest)),
              "a": (UA, dot(UA, P)), "b": (UB, dot(UB, P))}

    def meet(names):
        (n1, d1), (n2, d2), (n3, d3) = (planes[k] for k in names)
        det = dot(n1, cross(n2, n3))
        return scale(add(scale(cross(n2, n3), d1), scale(cross(n3, n1), d2), scale(cross(n1, n2), d3)), 1 / det)

    names = list(planes)
    corners = {}
    for skip in names:
        corners[skip] = meet([k for k in names if k != skip])
    on = {k: [corners[s] for s in names if s != k] for k in names}
    return on


def triangle(pts):
    a, b, c = pts
    n = cross(add(b, scale(a, -1)), add(c, scale(a, -1)))
    area = 0.5 * math.sqrt(dot(n, n))
    return area, scale(add(a, b, c), 1 / 3)


ON = wedge_vertices()
(AREA_A, CA), (AREA_B, CB) = triangle(ON["a"]), triangle(ON["b"])
TOP = ON["top"]


def tet_volume(pts):
    a, b, c, d = pts
    return abs(dot(add(b, scale(a, -1)), cross(add(c, scale(a, -1)), add(d, scale(a, -1))))) / 6


VOL = tet_volume([ON["a"][0], ON["a"][1], ON["a"][2], ON["b"][[p for p in range(3) if ON["b"][p] not in ON["a"]][0]]])


def wedge_fs(extra):
    """Friction-only wedge factor under weight + `extra` (N, world): N_A u_A + N_B u_B balances
    the applied force's part normal to the line of intersection s."""
    wvec = [0.0, 0.0, -RHO * G * VOL]
    f = add(wvec, extra)
    s = unit(cross(UA, UB))
    if dot(f, s) < 0:
        s = scale(s, -1)
    fp = add(f, scale(s, -dot(f, s)))
    # N_A (u_A.u_A) + N_B (u_A.u_B) = -fp.u_A, and likewise with u_B.
    a11, a12, a22 = dot(UA, UA), dot(UA, UB), dot(UB, UB)
    b1, b2 = -dot(fp, UA), -dot(fp, UB)
    det = a11 * a22 - a12 * a12
    na, nb = (b1 * a22 - b2 * a12) / det, (a11 * b2 - a12 * b1) / det
    tan = math.tan(math.radians(36))
    return (na + nb) * tan / dot(f, s), na, nb


NOTE_WEDGE = ("Hoek-Bray wedge in vector form (the wedge of wedge-slope.json, joints 40/130 and 60/220, phi 36, c 0): "
              "the applied force F (weight plus the loads) minus its part along the line of intersection s is balanced by "
              "the normal reactions N_A u_A + N_B u_B; FS = (N_A + N_B) tan phi / (F.s). Water: a level 34 m (6 m below the crest); "
              "U_i, the integral of g_w (H - z) over the wet part of plane i, pushes the wedge off it: F gets +U_i u_i. Geometry: the "
              "tetrahedron bounded by the top, the face and the two planes, computed in examples/make_load_examples.py")
def wet_force(tri, level):
    """The water force on a triangle, the integral of g_w (level - z) over its part below
    `level`: the triangle clipped at the level, then the (exact) centroid rule on a fan."""
    poly = []
    for i in range(3):
        p, q = tri[i], tri[(i + 1) % 3]
        if p[2] <= level:
            poly.append(p)
        if (p[2] - level) * (q[2] - level) < 0:
            t = (level - p[2]) / (q[2] - p[2])
            poly.append(add(p, scale(add(q, scale(p, -1)), t)))
    total = 0.0
    for i in range(1, len(poly) - 1):
        area, c = triangle([poly[0], poly[i], poly[i + 1]])
        total += GW * area * (level - c[2])
    return total


level = 34.0
ua_force = scale(UA, wet_force(ON["a"], level))
ub_force = scale(UB, wet_force(ON["b"], level))
alpha = 0.08
seis = scale([math.sin(math.radians(160)), math.cos(math.radians(160)), 0.0], alpha * RHO * G * VOL)
# The bolt: from the wedge's centroid 12.0 m into the slope (trend 340), plunging 10 degrees.
centroid = scale(add(*ON["a"], [c for c in ON["b"] if c not in ON["a"]][0]), 0.25)
e = [math.sin(math.radians(340)) * math.cos(math.radians(10)),
     math.cos(math.radians(340)) * math.cos(math.radians(10)), -math.sin(math.radians(10))]
T = 0.15 * RHO * G * VOL
bolt = scale(e, T)
for name, label, extra, loads in [
    ("wedge-slope-wet", "3DEC wedge, water table 6 m below the crest (both planes partly wet)", add(ua_force, ub_force),
     {"water": {"level": level}}),
    ("wedge-slope-seismic", "3DEC wedge, dry, seismic coefficient 0.08 out of the slope", seis,
     {"seismic": {"horizontal": alpha}}),
    ("wedge-slope-bolted", "3DEC wedge, dry, one pretensioned anchor into the slope", bolt,
     {"bolts": [{"id": "A1", "head": centroid, "anchor": add(centroid, scale(e, 12.0)),
                 "stiffness": 1e9, "capacity": T, "pretension": T}]}),
]:
    scene = json.loads(json.dumps(base))
    scene["label"] = label
    scene["loads"] = loads
    scene["joints"]["intact"]["drained"] = True
    scene["control"]["fos"]["min"] = 0.2
    fs, na, nb = wedge_fs(extra)
    write(name, scene, {"fos": fs, "fos_tolerance": 0.02, "note": NOTE_WEDGE})
    print(name, fs, na, nb)
print("dry wedge check", wedge_fs([0, 0, 0])[0], "volume", VOL)


# --- Earthquakes (contract 1.1 §3) ----------------------------------------------------------
def newmark(samples, dt, a_y, t_end, h=1e-6):
    """Newmark's rigid-plastic block: relative acceleration a_b(t) - a_y while it slides."""
    def at(t):
        x = t / dt
        k = int(x)
        a0 = samples[k] if k < len(samples) else 0.0
        a1 = samples[k + 1] if k + 1 < len(samples) else 0.0
        return a0 + (x - k) * (a1 - a0)
    t = v = u = 0.0
    while t < t_end:
        a = at(t + 0.5 * h) - a_y
        if v > 0 or a > 0:
            v1 = max(v + a * h, 0.0)
            u += 0.5 * (v + v1) * h
            v = v1
        t += h
    return u


pulse = [1.0] * 201 + [0.0]
cube = {
    "version": 1,
    "label": "Newmark: a 1 m cube on a flat base (phi 30) under a 1 g, 0.2 s base pulse along x",
    "gravity": [0, 0, -G],
    "materials": {"rock": {"density": RHO}},
    "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30}},
    "blocks": [
        {"id": "base", "material": "rock", "fixed": True, "box": {"center": [0, 0, -1], "size": [30, 6, 2]}},
        {"id": "b1", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [1, 1, 1]}},
    ],
    "control": {"duration": 0.6, "record_every": 10, "damping": {"contact": 0.3}},
    "loads": {"base_motion": {"dt": 0.001, "scale": G, "acceleration": {"x": pulse}}},
}
u = newmark([a * G for a in pulse], 0.001, math.tan(math.radians(30)) * G, 0.6, h=1e-5)
write("newmark-pulse", cube, {
    "newmark": {"block": "b1", "direction": [-1.0, 0.0, 0.0], "displacement": u, "tolerance": 0.02},
    "note": "Newmark's rigid-plastic block for the piecewise-linear record (u = V^2/(2gN)(1 - N/A) = 0.1436 m "
            "for an ideal step, V = A t0, N = tan 30, A = 1): the block lags the base by u along -x"})
print("newmark-pulse", u)

# The 3DEC wedge under a synthetic accelerogram: a sine sweep from 1 to 4 Hz with a
# trapezoidal envelope, peak 0.35 g, horizontal out of the slope (azimuth 160).
dt, dur = 0.005, 4.0
acc = []
for k in range(int(dur / dt) + 1):
    t = k * dt
    env = min(1.0, t / 0.5, (dur - t) / 1.0)
    f = 1.0 + 3.0 * t / dur
    acc.append(0.35 * env * math.sin(2 * math.pi * (1.0 + 1.5 * t / dur) * t))
az = math.radians(160)
quake = json.loads(json.dumps(base))
quake["label"] = "3DEC wedge under a synthetic accelerogram (0.35 g sine sweep, out of the slope)"
quake["control"] = {"duration": 5.0, "record_every": 20, "damping": {"contact": 0.3},
                    # Every block every 100 steps: the browser view steps through them (/frames).
                    "history": {"blocks": "all", "every": 100}}
quake["loads"] = {"base_motion": {"dt": dt, "scale": G, "acceleration": {
    "x": [round(a * math.sin(az), 6) for a in acc], "y": [round(a * math.cos(az), 6) for a in acc]}}}
line = unit(cross(UA, UB))
if line[2] > 0:
    line = scale(line, -1)
trend = math.degrees(math.atan2(line[0], line[1])) % 360
plunge = math.degrees(math.asin(-line[2]))
write("wedge-slope-quake", quake, {
    "block": "s3", "sliding": False,
    "mechanism": {"block": "s3", "trend_deg": trend, "plunge_deg": plunge, "tolerance_deg": 2.0},
    "note": "the wedge's dry factor is 1.10; shaken out of the slope at 0.35 g it slides (and stops once the shaking ends), along the line of "
            "intersection of its two planes (trend/plunge from the plane normals)"})
print("wedge-slope-quake", trend, plunge)
