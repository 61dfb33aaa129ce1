"""Inputs that are more than one grid: meshes (OBJ, STL, PLY, VTP), stacks of scanned
cross-sections and STEP parts. The modules, in the order the data flows through them:

    prepare      clean       weld, drop degenerate triangles, stitch cracks, collapse sliver strips
                 simplify    quadric collapse as far as the tolerance allows, measured both ways
                 edges       half-edges, rims and the edge-length graph the later stages share
    segment      slicing     plane sections of a mesh, chained into loops
                 bodies      a mesh cut along an axis into runs: ends, caps, junctions
                 divide      or: the simplified mesh in pieces of its own facets (unfold grows them)
                 branches    or: a body cut at its branches, along level sets through a field's saddles
    regions      regions     what a division yields: Part (a surface to stripe, its caps), PartsResult
                 runs        a mesh's runs and caps as Parts
                 caps        curved end faces, striped along an axis in their own plane
                 section_stack, step_faces   the Parts of a cross-section stack and of a STEP file
                 cad_faces   a STEP part's planes, cylinders, cones and fillets unrolled exactly
    directrices  directrices SectionSurface: a run's sections as directrices, the GridSurface protocol
                 fields      FieldSurface: level sets of a harmonic field over a sphere, disk or sleeve
    stripes      ..striping  the core, unchanged: stripes over each region and their flat pieces
    seams        seams       outlines cut finely where pieces meet, so both sides measure the same
    flatten      flatten     chooses the division, flattens every region, sews them into one pattern

Nothing here is imported by the core stripe modules (surface, rulings, stripes, unroll, pieces,
striping): they do not know where their directrices come from.
"""
