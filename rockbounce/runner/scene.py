"""One block impact on the embankment-face membrane, run INSIDE YADE.

Usage: ``yade -n -x scene.py INPUT.json OUTPUT.json``, or ``yade -n -x scene.py --serve``: impacts
one after another, one request ``{"input": PATH, "output": PATH}`` per line on stdin
(``rockbounce.runner.worker``), every scene built on an empty ``Omega``.

This is the only file of rockbounce that imports yade. It reads one impact and
its fidelity settings from INPUT.json, builds the "profilometer" membrane of
La Porta (2019, sections 6-8, Appendix B): grid nodes on a square grid of spacing
R/cell_ratio with a centre node in every cell, grid connections along the edges
and to the centres, four PFacets per cell, every node clumped to a vertical
support on the impact side (so the supports work in tension) whose far end is
fixed; edge nodes fixed; no gravity. The block is a sphere. The result (see
``rockbounce.space.OUTPUTS``) is written to OUTPUT.json.

Frame: the membrane lies in the x-z plane at y = 0, the outward normal n is +y,
the incident tangential direction t is +x, and a positive omega is the rolling
sense toward +t: angular velocity = omega * (n x t) = -omega * z.

Everything here runs on YADE's own Python (Debian's /usr/bin/python3); only the
standard library, numpy and yade are imported.
"""

import builtins
import json
import math
import os
import sys
import time

import numpy as np
import yade
from yade import O, utils
from yade import Vector3
from yade.gridpfacet import gridConnection, gridNode, pfacet
from yade.wrapper import (
    Bo1_GridConnection_Aabb,
    Bo1_PFacet_Aabb,
    Bo1_Sphere_Aabb,
    CohFrictMat,
    ForceResetter,
    FrictMat,
    Ig2_GridConnection_GridConnection_GridCoGridCoGeom,
    Ig2_GridConnection_PFacet_ScGeom,
    Ig2_GridNode_GridNode_GridNodeGeom6D,
    Ig2_PFacet_PFacet_ScGeom,
    Ig2_Sphere_GridConnection_ScGridCoGeom,
    Ig2_Sphere_PFacet_ScGridCoGeom,
    Ig2_Sphere_Sphere_ScGeom,
    InelastCohFrictMat,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_2xInelastCohFrictMat_InelastCohFrictPhys,
    Ip2_CohFrictMat_CohFrictMat_CohFrictPhys,
    Ip2_FrictMat_FrictMat_FrictPhys,
    Ip2_WireMat_WireMat_WirePhys,
    Law2_GridCoGridCoGeom_FrictPhys_CundallStrack,
    Law2_ScGeom6D_CohFrictPhys_CohesionMoment,
    Law2_ScGeom6D_InelastCohFrictPhys_CohesionMoment,
    Law2_ScGeom_FrictPhys_CundallStrack,
    Law2_ScGeom_WirePhys_WirePM,
    Law2_ScGridCoGeom_FrictPhys_CundallStrack,
    NewtonIntegrator,
    PyRunner,
    WireMat,
)

PROCESS_START = time.time()  # a single impact's wall-clock limit counts YADE's start-up and the building
HOST = {"pid": None}  # --serve: the host's process id; an impact stops when the host is gone

# Group masks. Two bodies may touch when their masks share a bit; bodies with the
# same mask never touch when that mask shares a bit with avoidSelfInteractionMask.
MEMBRANE_MASK = 1  # nodes, connections and PFacets of the face
SUPPORT_MASK = 2  # vertical support elements: touch nothing
BLOCK_MASK = 1 | 4  # touches the membrane only
# The thesis scripts: edge connections mask 1, centre connections mask 4,
# PFacets and nodes the default 1, only supports (2) avoided -> membrane
# self-contacts everywhere.
THESIS_CENTRE_MASK = 4


def material_parameters(support, overrides):
    """Material parameters of Appendix B (Table 12 elastic, Table 13 elasto-plastic).

    Where the thesis' tables and its scripts (Appendix C) differ, the scripts are
    followed, since they produced the published figures.
    """
    phi = math.radians(20.0)
    if support == "elastic":
        params = {
            "node": dict(young=4e7, poisson=0.3, density=3500.0, frictionAngle=phi),
            "connection": dict(young=4e7, poisson=0.3, density=1.0, frictionAngle=phi),
            "pfacet": dict(young=4e7, poisson=0.3, density=2650.0, frictionAngle=phi),
            "block": dict(young=4e7, poisson=0.3, frictionAngle=phi),
            "support": dict(
                young=2e8, poisson=0.3, density=3500.0, frictionAngle=phi,
                strainStressValues=[(0.001923, 38461.54), (0.15, 3.0e6), (0.35, 7.0e6), (0.45, 9.0e6)],
            ),
        }
    else:
        params = {
            "node": dict(young=4e7, poisson=0.3, density=4500.0, frictionAngle=phi),
            "connection": dict(young=4e7, poisson=0.3, density=1.0, frictionAngle=phi),
            "pfacet": dict(young=4e7, poisson=0.2, density=1500.0, frictionAngle=math.radians(30.0)),
            "block": dict(young=4e7, poisson=0.3, frictionAngle=phi),
            "support": dict(
                poisson=0.3, frictionAngle=phi, density=4500.0,
                epsilonMaxTension=17.0, epsilonMaxCompression=17.0,
                sigmaCompression=3.5e7, sigmaTension=1.0,
                compressionModulus=1e7, tensionModulus=1.5e6,
                creepTension=1.0, creepBending=0.5, creepTwist=0.5,
                unloadTension=10.0, unloadBending=1.0, unloadTwist=1.0,
                shearCohesion=1.0, nuBending=1.0, nuTwist=1.0,
            ),
        }
    for element, values in (overrides or {}).items():
        params[element].update(values)
    return params


class Membrane:
    """Builds the membrane and its supports; keeps the ids needed afterwards."""

    def __init__(self, radius, support, pfacets, fidelity, materials):
        self.radius = radius
        self.support = support
        self.fidelity = fidelity
        spacing = radius / fidelity["cell_ratio"]
        self.element_radius = radius / fidelity["element_radius_ratio"]
        # Cells in each direction: half-extents in block radii along t (x) and across (z).
        self.cells_x = 2 * max(1, int(math.ceil(fidelity["half_extent_t"] * radius / spacing)))
        self.cells_z = 2 * max(1, int(math.ceil(fidelity["half_extent_b"] * radius / spacing)))
        self.spacing = spacing
        self.offset_t = fidelity.get("offset_t", 0.0) * radius  # membrane centre shifted along +t
        # Where the block lands within a cell: the grid shifted by these fractions of a cell.
        self.grid_shift_t = fidelity["grid_shift_t"]
        self.grid_shift_b = fidelity["grid_shift_b"]
        self.materials = materials
        self.node_ids = []
        self.support_ids = []
        self.wire_pairs = []  # (foot, anchor) of each elastic support: a Wire interaction that can break
        self.pfacet_ids = []
        self._unclumped = []  # (foot, node, edge) awaiting _clump_supports
        self.coarse_ids = set()  # elements of cells coarser than the thesis' spacing (graded membrane)
        if fidelity.get("coarse_cell_max", 1) > 1:
            self._build_graded(pfacets)
        else:
            self._build(pfacets)

    def broken_wires(self):
        """How many elastic supports have lost their Wire interaction (strained past the last
        point of the stress-strain curve); 0 for the elasto-plastic supports."""
        return sum(1 for foot, anchor in self.wire_pairs
                   if not (O.interactions.has(foot, anchor) and O.interactions[foot, anchor].isReal))

    def _position(self, i, j, centre=False):
        shift = 0.5 if centre else 0.0
        x = (i + shift - self.cells_x / 2 + self.grid_shift_t) * self.spacing + self.offset_t
        z = (j + shift - self.cells_z / 2 + self.grid_shift_b) * self.spacing
        return x, z

    def _node(self, x, z, edge, support_radius=None, support_material="support"):
        thesis_masks = self.fidelity["self_contacts"]
        node = O.bodies.append(gridNode((x, 0.0, z), self.element_radius, wire=False, fixed=False,
                                        material="node", color=(0.9, 0.2, 0.1)))
        if not thesis_masks:
            O.bodies[node].groupMask = MEMBRANE_MASK
        self.node_ids.append(node)
        foot_y = 2.0 * self.element_radius
        anchor_y = self.fidelity["support_length"]
        if support_radius is None:
            support_radius = self.element_radius
        if self.support == "elastic":
            foot = O.bodies.append(utils.sphere((x, foot_y, z), self.element_radius, wire=True,
                                                fixed=False, material=support_material, mask=SUPPORT_MASK))
            anchor = O.bodies.append(utils.sphere((x, anchor_y, z), self.element_radius, wire=True,
                                                  fixed=True, material=support_material, mask=SUPPORT_MASK))
            utils.createInteraction(foot, anchor)
            self.wire_pairs.append((foot, anchor))
        else:
            foot = O.bodies.append(gridNode((x, foot_y, z), support_radius, wire=True, fixed=False,
                                            material=support_material))
            anchor = O.bodies.append(gridNode((x, anchor_y, z), support_radius, wire=True, fixed=True,
                                              material=support_material))
            O.bodies[foot].groupMask = SUPPORT_MASK
            O.bodies[anchor].groupMask = SUPPORT_MASK
            link = O.bodies.append(gridConnection(foot, anchor, support_radius, wire=True,
                                                  material="connection", mask=SUPPORT_MASK))
            O.bodies[link].bounded = False
        for body_id in (foot, anchor):
            O.bodies[body_id].bounded = False  # linked explicitly, never detected
        self._unclumped.append((foot, node, edge))
        return node

    def _clump_supports(self):
        """Clump every node to its support foot. YADE fixes a clump's mass when it is made,
        from its members' masses then, and a grid node only gets mass (its density times half
        of every connection at it) when connections are added: so clump after the membrane's
        connections, as the thesis' scripts do, or the membrane weighs nothing."""
        for foot, node, edge in self._unclumped:
            clump = O.bodies.clump([foot, node])
            # Edge supports fixed; inner clumps translate but do not rotate (thesis s.8).
            # The elastic model also blocks the in-plane motion (thesis s.7).
            if edge:
                O.bodies[clump].state.blockedDOFs = "xyzXYZ"
            elif self.support == "elastic":
                O.bodies[clump].state.blockedDOFs = "xzXYZ"
            else:
                O.bodies[clump].state.blockedDOFs = "XYZ"
            self.support_ids.append(clump)
        self._unclumped = []

    def mass(self):
        """Mass of the membrane and its support feet [kg]: the sum over the clumps."""
        return sum(O.bodies[clump].state.mass for clump in self.support_ids)

    def _build(self, pfacets):
        nx, nz = self.cells_x, self.cells_z
        thesis_masks = self.fidelity["self_contacts"]
        edge_mask = MEMBRANE_MASK
        centre_mask = THESIS_CENTRE_MASK if thesis_masks else MEMBRANE_MASK
        corner = {}
        centre = {}
        for i in range(nx + 1):
            for j in range(nz + 1):
                x, z = self._position(i, j)
                corner[i, j] = self._node(x, z, edge=i in (0, nx) or j in (0, nz))
        for i in range(nx):
            for j in range(nz):
                x, z = self._position(i, j, centre=True)
                centre[i, j] = self._node(x, z, edge=False)
        r = self.element_radius
        for i in range(nx + 1):
            for j in range(nz + 1):
                if j < nz:
                    O.bodies.append(gridConnection(corner[i, j], corner[i, j + 1], r, material="connection",
                                                   mask=edge_mask))
                if i < nx:
                    O.bodies.append(gridConnection(corner[i, j], corner[i + 1, j], r, material="connection",
                                                   mask=edge_mask))
        for (i, j), c in centre.items():
            for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                O.bodies.append(gridConnection(c, corner[i + di, j + dj], r, material="connection",
                                               mask=centre_mask))
        self._clump_supports()
        if pfacets:
            for (i, j), c in centre.items():
                ring = [corner[i, j], corner[i + 1, j], corner[i + 1, j + 1], corner[i, j + 1]]
                for k in range(4):
                    facet = O.bodies.append(pfacet(ring[k], ring[(k + 1) % 4], c, wire=False, material="pfacet"))
                    if not thesis_masks:
                        O.bodies[facet].groupMask = MEMBRANE_MASK
                    self.pfacet_ids.append(facet)
        self.corner = corner
        self.centre = centre

    def _graded_cells(self):
        """Square cells (i, j, size) in units of the thesis' cell, tiling the membrane: cells of
        one thesis spacing over the fine zone (where the block can touch: ``fine_half_extent``
        block radii around the landing point, stretched along +t by ``fine_extra_t`` block radii
        for the slide), doubling in size away from it up to ``coarse_cell_max``: a coarser cell lies
        outside the fine zone and at least its size - 2 cells from it."""
        largest = self.fidelity["coarse_cell_max"]
        half = self.fidelity["fine_half_extent"] * self.fidelity["cell_ratio"]
        centre_i = self.cells_x / 2 - self.grid_shift_t - self.offset_t / self.spacing
        centre_j = self.cells_z / 2 - self.grid_shift_b
        fine_extra = self.fidelity["fine_extra_t"] * self.radius / self.spacing
        zone = (centre_i - half, centre_i + half + fine_extra, centre_j - half, centre_j + half)

        def distance(i, j, size):
            gap_i = max(zone[0] - (i + size), i - zone[1], 0.0)
            gap_j = max(zone[2] - (j + size), j - zone[3], 0.0)
            return max(gap_i, gap_j)

        cells = []
        pending = [(i, j, largest) for i in range(0, self.cells_x, largest) for j in range(0, self.cells_z, largest)]
        while pending:
            i, j, size = pending.pop()
            gap = distance(i, j, size)
            if size == 1 or (gap > 0 and gap >= size - 2):
                cells.append((i, j, size))
            else:
                half_size = size // 2
                pending += [(i + di, j + dj, half_size) for di in (0, half_size) for dj in (0, half_size)]
        return sorted(cells)

    def _build_graded(self, pfacets):
        """The graded membrane (a fidelity-ladder lever, see ``rockbounce.runner.fidelity``): the
        thesis' cells and PFacets where the block can touch, coarser cells of connections only
        farther out, sized so that every square metre keeps the thesis' membrane stiffness, mass
        and support stiffness. In YADE a grid connection of radius r and length L has axial
        stiffness E pi r^2 / L and gives its nodes a mass density pi r^2 L: with r^2 growing as L
        both stay the same per unit area. A support's stiffness grows as its radius (the
        InelastCohFrictPhys of two grid nodes), so a node's support radius grows as the area it
        carries, and the support's density falls as that area so its mass per unit area holds. An
        elastic support (a wire) pulls with its stress times its cross-section: its diameter grows as
        the square root of the area, and its foot's density as the area (the foot keeps its radius)."""
        largest = self.fidelity["coarse_cell_max"]
        if largest & (largest - 1):
            raise ValueError("coarse_cell_max must be a power of two, not %r" % largest)
        if self.fidelity["self_contacts"]:
            raise ValueError("the graded membrane detects block-membrane contacts only (self_contacts false)")
        # The membrane padded to whole coarse cells (centred as before: _position centres it).
        self.cells_x = largest * int(math.ceil(self.cells_x / largest))
        self.cells_z = largest * int(math.ceil(self.cells_z / largest))
        nx, nz = self.cells_x, self.cells_z
        cells = self._graded_cells()
        # Area each node carries, in thesis cells: half a cell's area to its centre node, an
        # eighth to each corner (a node inside the thesis' membrane carries 1/2).
        carried = {}
        for i, j, size in cells:
            for corner_key in ((i, j), (i + size, j), (i + size, j + size), (i, j + size)):
                carried[corner_key] = carried.get(corner_key, 0.0) + size * size / 8.0
        base = next(material for material in self.materials if material.label == "support")
        support_materials = {}

        def support_of(area):
            """(radius, material label) of a support carrying ``area`` thesis cells."""
            scale = area / 0.5
            if abs(scale - 1.0) < 1e-12:
                return self.element_radius, "support"
            key = round(scale, 9)
            if key not in support_materials:
                values = {k: v for k, v in base.dict().items() if k not in ("id", "label")}
                if self.support == "elastic":
                    values["diameter"] = base.diameter * math.sqrt(scale)
                    values["density"] = base.density * scale
                else:
                    values["density"] = base.density / scale
                label = "support x%.9g" % scale
                O.materials.append(type(base)(label=label, **values))
                support_materials[key] = label
            radius = self.element_radius if self.support == "elastic" else self.element_radius * scale
            return radius, support_materials[key]

        corner = {}
        for key in sorted(carried):
            x, z = self._position(*key)
            radius, material = support_of(carried[key])
            corner[key] = self._node(x, z, edge=key[0] in (0, nx) or key[1] in (0, nz),
                                     support_radius=radius, support_material=material)
        centre = {}
        for i, j, size in cells:
            x, z = self._position(i + size / 2.0, j + size / 2.0)
            radius, material = support_of(size * size / 2.0)
            centre[i, j, size] = self._node(x, z, edge=False, support_radius=radius, support_material=material)
        r = self.element_radius
        edges = set()
        for i, j, size in cells:
            sides = (((i, j), (1, 0)), ((i, j + size), (1, 0)), ((i, j), (0, 1)), ((i + size, j), (0, 1)))
            for (si, sj), (di, dj) in sides:
                on_side = [(si + k * di, sj + k * dj) for k in range(size + 1) if (si + k * di, sj + k * dj) in corner]
                edges.update(zip(on_side, on_side[1:]))
        fine_nodes = {key for i, j, size in cells if size == 1
                      for key in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))}
        coarse_nodes = set(corner) - fine_nodes
        for a, b in sorted(edges):
            length = abs(b[0] - a[0]) + abs(b[1] - a[1])
            link = O.bodies.append(gridConnection(corner[a], corner[b], r * math.sqrt(length),
                                                  material="connection", mask=MEMBRANE_MASK))
            if length > 1:
                self.coarse_ids.add(link)
        for (i, j, size), c in centre.items():
            for key in ((i, j), (i + size, j), (i + size, j + size), (i, j + size)):
                link = O.bodies.append(gridConnection(c, corner[key], r * math.sqrt(size), material="connection",
                                                      mask=MEMBRANE_MASK))
                if size > 1:
                    self.coarse_ids.add(link)
        self._clump_supports()
        for (i, j, size), c in centre.items():
            if size > 1:
                self.coarse_ids.add(c)
                O.bodies[c].bounded = False  # its connections carry the geometry
        for key in coarse_nodes:
            self.coarse_ids.add(corner[key])
            O.bodies[corner[key]].bounded = False
        if pfacets:
            for (i, j, size), c in centre.items():
                if size > 1:
                    continue
                ring = [corner[i, j], corner[i + 1, j], corner[i + 1, j + 1], corner[i, j + 1]]
                for k in range(4):
                    facet = O.bodies.append(pfacet(ring[k], ring[(k + 1) % 4], c, wire=False, material="pfacet"))
                    O.bodies[facet].groupMask = MEMBRANE_MASK
                    self.pfacet_ids.append(facet)
        self.corner = corner
        self.centre = centre
        self.cells = cells


def build_engines(support, self_contacts, verlet_distance=None):
    """YADE's engines; ``verlet_distance`` [m] enlarges the bounding boxes so that the collider
    runs only when a body has moved that far (None: YADE's default)."""
    ig2 = [
        Ig2_Sphere_Sphere_ScGeom(),
        Ig2_GridNode_GridNode_GridNodeGeom6D(),
        Ig2_Sphere_GridConnection_ScGridCoGeom(),
        Ig2_Sphere_PFacet_ScGridCoGeom(),
    ]
    law2 = [
        Law2_ScGeom6D_CohFrictPhys_CohesionMoment(),
        Law2_ScGeom_FrictPhys_CundallStrack(),
        Law2_ScGridCoGeom_FrictPhys_CundallStrack(),
    ]
    if self_contacts:  # the membrane's own elements touching each other (thesis)
        ig2 += [Ig2_GridConnection_GridConnection_GridCoGridCoGeom(), Ig2_GridConnection_PFacet_ScGeom(),
                Ig2_PFacet_PFacet_ScGeom()]
        law2 += [Law2_GridCoGridCoGeom_FrictPhys_CundallStrack()]
    ip2 = [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True, setCohesionOnNewContacts=False),
           Ip2_FrictMat_FrictMat_FrictPhys()]
    if support == "elastic":
        ip2.append(Ip2_WireMat_WireMat_WirePhys())
        law2.append(Law2_ScGeom_WirePhys_WirePM())
    else:
        ip2.append(Ip2_2xInelastCohFrictMat_InelastCohFrictPhys())
        law2.append(Law2_ScGeom6D_InelastCohFrictPhys_CohesionMoment())
    collider = InsertionSortCollider([Bo1_PFacet_Aabb(), Bo1_Sphere_Aabb(), Bo1_GridConnection_Aabb()])
    collider.avoidSelfInteractionMask = SUPPORT_MASK if self_contacts else (MEMBRANE_MASK | SUPPORT_MASK)
    if verlet_distance is not None:
        collider.verletDist = verlet_distance
    O.engines = [
        ForceResetter(),
        collider,
        InteractionLoop(ig2, ip2, law2),
        NewtonIntegrator(gravity=(0, 0, 0), damping=0.01, label="newton"),
    ]


def stable_dt_estimate(block_id, block_radius, block_young, element_radius, pfacet_young, coarse_ids=frozenset()):
    """Critical time step of the assembled scene [s].

    Gershgorin bound on the largest eigenfrequency of the mass-spring network:
    omega_max^2 <= max_i 2 K_i / m_i, with K_i the sum of the normal stiffnesses of
    body i's interactions, plus one block contact (the block against a PFacet or
    connection of radius ``element_radius``) per link of the body, since the block can
    press on every element around a node at once; so dt_crit >= min_i sqrt(2 m_i / K_i).
    The block itself is checked against the same contact stiffness. The nodes of a graded
    membrane's coarse cells (``coarse_ids``) are left out: the bound would count their supports'
    unused ``kn`` (which grows as the square of the support's radius), while the stiffness their
    laws use and their mass grow alike, so they are no more critical than the thesis' nodes.
    """
    k_contact = 2.0 * block_young * block_radius * pfacet_young * element_radius / (
        block_young * block_radius + pfacet_young * element_radius)
    stiffness = {}
    coarse_owners = set()
    for inter in O.interactions:
        if not inter.isReal:
            continue
        phys = inter.phys
        k = getattr(phys, "kn", 0.0) or 0.0
        for attr in ("knT", "knC", "kUnload", "kTUnld"):
            k = max(k, getattr(phys, attr, 0.0) or 0.0)
        for body_id in (inter.id1, inter.id2):
            body = O.bodies[body_id]
            owner = body.clumpId if body.isClumpMember else body_id
            if body_id in coarse_ids:
                coarse_owners.add(owner)
            links = 1 if body.groupMask == SUPPORT_MASK else 2  # itself + a block contact
            stiffness[owner] = stiffness.get(owner, 0.0) + k + (links - 1) * k_contact
    best = math.inf
    for owner, k in stiffness.items():
        state = O.bodies[owner].state
        if state.blockedDOFs == "xyzXYZ" or not O.bodies[owner].dynamic or owner in coarse_owners:
            continue
        best = min(best, math.sqrt(2.0 * state.mass / k))
    best = min(best, math.sqrt(2.0 * O.bodies[block_id].state.mass / (4.0 * k_contact)))
    return best


def face_components(vel, angvel):
    """(vn, vt, omega) in the face frame: n = +y, t = +x, rolling axis n x t = -z."""
    return vel[1], vel[0], -angvel[2]


class ImpactMonitor:
    """Samples the block every few steps and stops the run when the impact is over.

    Stops with ``status``: ok (separated and moving away for ``separation_hold``
    seconds), no_contact, not_separated (``max_time`` reached), unstable (NaN,
    kinetic energy growing past ``energy_growth_limit`` x the input, or the block
    through the membrane), or timeout (wall-clock or step limit).
    """

    def __init__(self, block, mass, inertia, energy_in, approach_time, settings, wall_limit, step_limit,
                 membrane_nodes, coarse_ids=frozenset(), started=PROCESS_START):
        self.block, self.mass, self.inertia, self.energy_in = block, mass, inertia, energy_in
        self.membrane_nodes = membrane_nodes
        self.coarse_ids = coarse_ids  # elements of a graded membrane's coarse cells
        self.coarse_contact_samples = 0  # samples at which the block touched one of them
        self.deflection_max = 0.0  # m, deepest membrane node below the face plane
        self.approach_time = approach_time
        self.settings = settings
        self.wall_limit, self.step_limit = wall_limit, step_limit
        self.started = started  # time.time() from which wall_limit counts
        self.status, self.message = None, ""
        self.t_first = self.t_last_contact = self.y_first = self.t_y_min = None
        self.y_min = math.inf
        self.force_max = 0.0  # N, peak of the sample-period-averaged contact force
        self.force_peak_instant = 0.0  # N, peak of the instantaneous force at the samples
        self.previous = None  # (time, velocity) at the previous sample
        self.separated = False

    def stop(self, status, message=""):
        self.status, self.message = status, message
        O.pause()

    def sample(self):
        state = O.bodies[self.block].state
        pos, vel, angvel = state.pos, state.vel, state.angVel
        now = O.time
        if not all(math.isfinite(v) for v in (pos[0], pos[1], vel[0], vel[1], angvel[2])):
            return self.stop("unstable", "NaN in the block state at t=%.6g s" % now)
        force = O.forces.f(self.block).norm()
        # Touching without pushing (a block rolling off a weightless membrane) is not contact.
        in_contact = (force > self.settings["contact_force_fraction"] * self.force_peak_instant
                      and any(i.isReal for i in O.bodies[self.block].intrs()))
        if self.previous is not None and now > self.previous[0]:
            # No gravity: the block's momentum changes by contact only, so m |dv| / dt is
            # the contact force averaged over the sample period.
            averaged = self.mass * (vel - self.previous[1]).norm() / (now - self.previous[0])
            self.force_max = max(self.force_max, averaged)
        self.force_peak_instant = max(self.force_peak_instant, force)
        self.previous = (now, Vector3(vel))
        if in_contact and self.coarse_ids and any(
                i.isReal and (i.id2 if i.id1 == self.block else i.id1) in self.coarse_ids
                for i in O.bodies[self.block].intrs()):
            self.coarse_contact_samples += 1
        if in_contact:
            if self.t_first is None:
                self.t_first, self.y_first = now, pos[1]
            self.t_last_contact = now
        if self.t_first is not None and pos[1] < self.y_min:
            self.y_min, self.t_y_min = pos[1], now
        if self.t_first is not None and now - self.t_last_contact < self.settings["separation_hold"]:
            lowest = min(O.bodies[i].state.pos[1] for i in self.membrane_nodes)
            self.deflection_max = max(self.deflection_max, -lowest)
        kinetic = 0.5 * self.mass * vel.squaredNorm() + 0.5 * self.inertia * angvel.squaredNorm()
        settings = self.settings
        if kinetic > settings["energy_growth_limit"] * self.energy_in:
            return self.stop("unstable", "block kinetic energy grew to %.3g x its initial value at t=%.6g s"
                             % (kinetic / self.energy_in, now))
        if self.t_first is not None and pos[1] < -settings["support_length"]:
            return self.stop("unstable", "block passed through the membrane at t=%.6g s" % now)
        if self.t_first is None and now > 3.0 * self.approach_time + settings["separation_hold"]:
            return self.stop("no_contact", "no contact after %.6g s" % now)
        if (self.t_first is not None and not in_contact and vel[1] > 0
                and now - self.t_last_contact >= settings["separation_hold"]):
            if settings["stop_on_separation"]:
                return self.stop("ok")
            self.separated = True  # a fixed-duration run goes on to max_time
        if now >= settings["max_time"]:
            if self.separated:
                return self.stop("ok")
            return self.stop("not_separated", "block still in contact or not moving away at t=%.6g s" % now)
        if HOST["pid"] is not None and os.getppid() != HOST["pid"]:
            return self.stop("crashed", "the host process is gone")
        if time.time() - self.started > self.wall_limit:
            return self.stop("timeout", "wall-clock limit of %.6g s reached at t=%.6g s" % (self.wall_limit, now))
        if self.step_limit is not None and O.iter >= self.step_limit:
            return self.stop("timeout", "step limit of %d reached at t=%.6g s" % (self.step_limit, now))


def run(spec, started=PROCESS_START):
    impact = spec["impact"]
    fid = spec["fidelity"]
    settings = fid["settings"]
    radius = impact["radius"]
    speed = impact["velocity"]
    angle = math.radians(impact["angle"])
    omega = impact["omega"]
    density = impact["density"]
    support = spec["support"]
    use_pfacets = spec["pfacets"]
    params = material_parameters(support, spec.get("materials"))
    element_radius = radius / settings["element_radius_ratio"]
    if support == "elastic":
        params["support"]["diameter"] = 2.0 * element_radius  # wire diameter 2 r (Appendix C)
    O.reset()
    add_materials(params, support, density)
    verlet = settings.get("verlet_distance")
    build_engines(support, settings["self_contacts"], None if verlet is None else verlet * element_radius)
    membrane = Membrane(radius, support, use_pfacets, settings, O.materials)
    # Block: starts just clear of the membrane, aimed at the central node.
    gap = settings["initial_gap_ratio"] * radius
    y0 = radius + element_radius + gap
    vn_in = -speed * math.sin(angle)
    vt_in = speed * math.cos(angle)
    # Move the start back along the trajectory so that the first touch happens at x=0.
    x0 = -gap / math.tan(angle) if angle < math.pi / 2 - 1e-12 else 0.0
    block = O.bodies.append(utils.sphere((x0, y0, 0.0), radius, material="block", mask=BLOCK_MASK,
                                         color=(0.2, 0.4, 0.9)))
    O.bodies[block].state.vel = (vt_in, vn_in, 0.0)
    O.bodies[block].state.angVel = (0.0, 0.0, -omega)
    mass = O.bodies[block].state.mass
    inertia = 0.4 * mass * radius ** 2
    energy_in = 0.5 * mass * speed ** 2 + 0.5 * inertia * omega ** 2

    # One step with dt ~ 0 creates the cohesive links, then the time step is chosen.
    O.dt = 1e-12
    O.step()
    dt_mode = settings["dt"]
    dt_estimate = stable_dt_estimate(block, radius, params["block"]["young"], element_radius,
                                     params["pfacet"]["young"], membrane.coarse_ids)
    if dt_mode == "stable":
        dt = settings["dt_safety"] * dt_estimate  # a fraction of the critical step
    else:
        dt = float(dt_mode)
    dt *= spec.get("dt_factor", 1.0)
    O.dt = dt
    # Contact detection needs the block's contact point to move a fraction of an element
    # radius per step; past that the run may finish but its answer drifts (stability map).
    travel = (speed + abs(omega) * radius) * dt / element_radius
    if settings["max_travel_per_step"] is not None and travel > settings["max_travel_per_step"]:
        return {"status": "unstable", "dt": dt, "dt_estimate": dt_estimate, "steps": 0,
                "yade_version": yade.config.version,
                "message": "time step %.3g s too large: the contact point moves %.2f element radii a step "
                           "(limit %.2f)" % (dt, travel, settings["max_travel_per_step"])}
    O.trackEnergy = bool(settings.get("track_energy", True))

    monitor = ImpactMonitor(block, mass, inertia, energy_in, gap / max(abs(vn_in), 1e-9), settings,
                            wall_limit=spec.get("wall_limit", math.inf), step_limit=spec.get("max_steps"),
                            membrane_nodes=membrane.node_ids, coarse_ids=membrane.coarse_ids, started=started)
    period = max(1, int(round(settings["sample_period"] / dt)))
    if spec.get("max_steps"):
        period = min(period, int(spec["max_steps"]))
    builtins.rockbounce_sample = monitor.sample  # PyRunner commands run in YADE's namespace
    O.engines = O.engines + [PyRunner(iterPeriod=period, command="rockbounce_sample()")]
    start = time.time()
    O.run()
    O.wait()
    wall = time.time() - start
    status, message = monitor.status, monitor.message
    t_first = monitor.t_first

    state = O.bodies[block].state
    vn_out, vt_out, omega_out = face_components(state.vel, state.angVel)
    result = {
        "status": status,
        "message": message,
        "vn_in": vn_in,
        "vt_in": vt_in,
        "omega_in": omega,
        "vn_out": vn_out,
        "vt_out": vt_out,
        "omega_out": omega_out,
        "energy_in": energy_in,
        "force_max": monitor.force_max if t_first is not None else math.nan,
        "penetration_max": (monitor.y_first - monitor.y_min) if t_first is not None else math.nan,
        "membrane_deflection_max": monitor.deflection_max if t_first is not None else math.nan,
        "contact_duration": (monitor.t_last_contact - t_first) if t_first is not None else math.nan,
        "time_to_max_penetration": (monitor.t_y_min - t_first) if t_first is not None else math.nan,
        "wall_time": wall,
        "steps": O.iter,
        "dt": dt,
        "dt_estimate": dt_estimate,
        "n_bodies": len(O.bodies),
        "n_interactions": sum(1 for i in O.interactions if i.isReal),
        "yade_version": yade.config.version,
        "force_peak_instant": monitor.force_peak_instant,
        "mass": mass,
        "membrane_cells": [membrane.cells_x, membrane.cells_z],
        "supports_broken": membrane.broken_wires(),
        "membrane_mass": membrane.mass(),
        "coarse_contact_samples": monitor.coarse_contact_samples,
    }
    energy_out = 0.5 * mass * state.vel.squaredNorm() + 0.5 * inertia * state.angVel.squaredNorm()
    result["energy_out"] = energy_out
    if O.trackEnergy:
        terms = dict(O.energy.items())
        result["energy_terms"] = {k: float(v) for k, v in terms.items()}
        result["energy_plastic"] = float(terms.get("plastDissip", 0.0))
    result["energy_membrane"] = float(utils.kineticEnergy() - energy_out)
    return result


def add_materials(params, support, block_density):
    O.materials.append(CohFrictMat(normalCohesion=3e100, shearCohesion=3e100, momentRotationLaw=False,
                                   label="node", **params["node"]))
    O.materials.append(CohFrictMat(normalCohesion=3e100, shearCohesion=3e100, momentRotationLaw=False,
                                   label="connection", **params["connection"]))
    O.materials.append(FrictMat(label="pfacet", **params["pfacet"]))
    O.materials.append(FrictMat(density=block_density, label="block", **params["block"]))
    if support == "elastic":
        O.materials.append(WireMat(isDoubleTwist=False, label="support", **params["support"]))
    else:
        O.materials.append(InelastCohFrictMat(label="support", **params["support"]))


def execute(input_path, output_path, started):
    """Run the impact of INPUT.json and write OUTPUT.json (atomically: it appears complete)."""
    with open(input_path) as handle:
        spec = json.load(handle)
    try:
        result = run(spec, started)
    except Exception as error:  # reported as a crashed run, with the reason
        import traceback
        result = {"status": "crashed", "message": "%s: %s" % (type(error).__name__, error),
                  "traceback": traceback.format_exc()}
    with open(output_path + ".tmp", "w") as handle:
        json.dump(result, handle, allow_nan=True)
    os.replace(output_path + ".tmp", output_path)


def main(argv):
    if argv[1] == "--serve":
        HOST["pid"] = os.getppid()
        for line in sys.stdin:  # until the host closes stdin
            request = json.loads(line)
            execute(request["input"], request["output"], time.time())
            if os.getppid() != HOST["pid"]:
                break
    else:
        execute(argv[1], argv[2], PROCESS_START)


main(sys.argv)
