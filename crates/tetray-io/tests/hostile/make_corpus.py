#!/usr/bin/env python3
"""Writes the hostile corpus next to this script: small broken files that every reader must refuse with an
error naming the file and a place in it, never a panic. tests/robustness.rs lists what each must say.
Run it again after changing it; the files are checked in so the tests need no Python."""

import base64
import os
import random
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))


def write(name, data):
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data)


# ---- legacy VTK ---------------------------------------------------------------------------------------
HEAD = "# vtk DataFile Version 3.0\nhostile\nASCII\nDATASET UNSTRUCTURED_GRID\n"
POINTS = "POINTS 5 float\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1\n"
CELLS = "CELLS 2 10\n4 0 1 2 3\n4 1 2 3 4\n"
TYPES = "CELL_TYPES 2\n10\n10\n"
DATA = "POINT_DATA 5\nSCALARS s float\nLOOKUP_TABLE default\n1 2 3 4 5\n"
GOOD = HEAD + POINTS + CELLS + TYPES + DATA

write("vtk_empty.vtk", "")
write("vtk_bad_magic.vtk", "this is not a VTK file\n" + GOOD)
write("vtk_polydata.vtk", GOOD.replace("UNSTRUCTURED_GRID", "POLYDATA"))
write("vtk_truncated_points.vtk", HEAD + "POINTS 5 float\n0 0 0\n1 0 0\n0 1 0\n")
write("vtk_wrong_cell_count.vtk", GOOD.replace("CELLS 2 10", "CELLS 3 15"))
write("vtk_cell_count_prefix.vtk", GOOD.replace("4 0 1 2 3\n", "5 0 1 2 3\n"))
write("vtk_negative_index.vtk", GOOD.replace("4 1 2 3 4\n", "4 1 2 3 -4\n"))
write("vtk_index_out_of_range.vtk", GOOD.replace("4 1 2 3 4\n", "4 1 2 3 5\n"))
write("vtk_nan_coordinate.vtk", GOOD.replace("0 1 0\n", "0 nan 0\n"))
write("vtk_huge_points.vtk", HEAD + "POINTS 1000000000000 float\n0 0 0\n" + CELLS + TYPES)
write("vtk_huge_cells.vtk", HEAD + POINTS + "CELLS 1000000000000 5000000000000\n4 0 1 2 3\n" + TYPES)
write("vtk_overflowing_count.vtk", HEAD + "POINTS 99999999999999999999999 float\n0 0 0\n")
write("vtk_huge_field_tuples.vtk", HEAD + "FIELD FieldData 1\nt 4294967296 4294967296 float\n1\n" + POINTS)
write("vtk_garbage_token.vtk", GOOD.replace("1 1 1\n", "1 1abc 1\n"))
write("vtk_unknown_cell_type.vtk", GOOD.replace("CELL_TYPES 2\n10\n10\n", "CELL_TYPES 2\n10\n99\n"))
write("vtk_negative_cell_type.vtk", GOOD.replace("CELL_TYPES 2\n10\n10\n", "CELL_TYPES 2\n-1\n10\n"))
HEX_POINTS = "POINTS 8 float\n0 0 0 1 0 0 1 1 0 0 1 0 0 0 1 1 0 1 1 1 1 0 1 1\n"
write("vtk_hexahedron_seven_points.vtk", HEAD + HEX_POINTS + "CELLS 1 8\n7 0 1 2 3 4 5 6\nCELL_TYPES 1\n12\n")
write("vtk_polyhedron.vtk", HEAD + HEX_POINTS + "CELLS 1 9\n8 0 1 2 3 4 5 6 7\nCELL_TYPES 1\n42\n")
write("vtk_collapsed_only.vtk", HEAD + HEX_POINTS + "CELLS 1 9\n8 0 0 0 0 1 1 1 1\nCELL_TYPES 1\n12\n")
write("vtk_only_triangles.vtk", HEAD + POINTS + "CELLS 2 8\n3 0 1 2\n3 1 2 3\nCELL_TYPES 2\n5\n5\n")
write("vtk_wrong_node_count.vtk", GOOD.replace("CELLS 2 10\n4 0 1 2 3\n", "CELLS 2 9\n3 0 1 2\n"))
write("vtk_repeated_vertex.vtk", GOOD.replace("4 0 1 2 3\n", "4 0 1 1 3\n"))
write("vtk_wrong_point_data_count.vtk", GOOD.replace("POINT_DATA 5", "POINT_DATA 6"))
write("vtk_cell_types_before_cells.vtk", HEAD + POINTS + TYPES + CELLS)
write("vtk_unknown_keyword.vtk", GOOD.replace("POINT_DATA 5", "BLAH 5"))
write("vtk_scalars_outside_data.vtk", HEAD + POINTS + CELLS + TYPES + "SCALARS s float\n1 2 3 4 5\n")
write("vtk_unknown_data_type.vtk", GOOD.replace("POINTS 5 float", "POINTS 5 quaternion"))
write("vtk_missing_cell_types.vtk", HEAD + POINTS + CELLS)
write(
    "vtk_5x_decreasing_offsets.vtk",
    HEAD + POINTS + "CELLS 3 8\nOFFSETS vtktypeint64\n0 5 4\nCONNECTIVITY vtktypeint64\n0 1 2 3 1 2 3 4\n" + TYPES,
)


def binary_vtk(points=5, cut=None, extra=b""):
    out = b"# vtk DataFile Version 3.0\nhostile\nBINARY\nDATASET UNSTRUCTURED_GRID\n"
    out += extra
    coords = [0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1]
    out += b"POINTS %d float\n" % points + struct.pack(">15f", *coords) + b"\n"
    out += b"CELLS 2 10\n" + struct.pack(">10i", 4, 0, 1, 2, 3, 4, 1, 2, 3, 4) + b"\n"
    out += b"CELL_TYPES 2\n" + struct.pack(">2i", 10, 10) + b"\n"
    return out if cut is None else out[:cut]


write("vtk_binary_truncated.vtk", binary_vtk(cut=120))
write("vtk_binary_huge_points.vtk", binary_vtk(points=10**12))
write("vtk_binary_huge_field.vtk", binary_vtk(extra=b"FIELD FieldData 1\nt 1 1000000000000 float\n" + b"\0" * 16))
write("vtk_binary_string_field.vtk", binary_vtk(extra=b"FIELD FieldData 1\nnames 1 1 string\nabc\n"))
write(
    "vtk_binary_out_of_range.vtk",
    binary_vtk().replace(struct.pack(">5i", 4, 1, 2, 3, 4), struct.pack(">5i", 4, 1, 2, 3, 2**31 - 1)),
)

# ---- VTU ----------------------------------------------------------------------------------------------


def vtu(points_array=None, connectivity="0 1 2 3 1 2 3 4", offsets="4 8", types="10 10", root_attrs="",
        n_points=5, piece_extra="", appended=b"", compressor=""):
    points_array = points_array or '<DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0 0 0 1 1 1 1</DataArray>'
    xml = (
        '<?xml version="1.0"?>\n'
        f'<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt32"{compressor}{root_attrs}>\n'
        f'<UnstructuredGrid>\n<Piece NumberOfPoints="{n_points}" NumberOfCells="2">\n'
        '<PointData><DataArray type="Float32" Name="s" format="ascii">1 2 3 4 5</DataArray></PointData>\n'
        f"<Points>{points_array}</Points>\n"
        "<Cells>\n"
        f'<DataArray type="Int64" Name="connectivity" format="ascii">{connectivity}</DataArray>\n'
        f'<DataArray type="Int64" Name="offsets" format="ascii">{offsets}</DataArray>\n'
        f'<DataArray type="UInt8" Name="types" format="ascii">{types}</DataArray>\n'
        f"</Cells>{piece_extra}\n</Piece>\n</UnstructuredGrid>\n"
    ).encode()
    if appended:
        xml += b'<AppendedData encoding="raw">\n_' + appended + b"\n</AppendedData>\n"
    return xml + b"</VTKFile>\n"


ZLIB = ' compressor="vtkZLibDataCompressor"'
COORDS = struct.pack("<15f", 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1)


def points_b64(payload):
    return f'<DataArray type="Float32" NumberOfComponents="3" format="binary">{payload}</DataArray>'


def b64(b):
    return base64.b64encode(b).decode()


write("vtu_bad_xml.vtu", vtu().replace(b"</Cells>", b"</Cellz>"))
write("vtu_polydata.vtu", vtu().replace(b'type="UnstructuredGrid"', b'type="PolyData"'))
write("vtu_unknown_data_type.vtu", vtu().replace(b'type="Float32" Name="s"', b'type="Float128" Name="s"'))
write("vtu_too_few_values.vtu", vtu().replace(b"0 0 1 1 1 1</DataArray>", b"0 0 1 1 1</DataArray>"))
write("vtu_garbage_value.vtu", vtu().replace(b">1 2 3 4 5<", b">1 2 x 4 5<"))
write("vtu_negative_index.vtu", vtu(connectivity="0 1 2 3 1 2 3 -1"))
write("vtu_index_out_of_range.vtu", vtu(connectivity="0 1 2 3 1 2 3 5"))
write("vtu_decreasing_offsets.vtu", vtu(offsets="8 4"))
write("vtu_huge_points.vtu", vtu(n_points=10**12))
write("vtu_huge_components.vtu", vtu().replace(b'NumberOfComponents="3"', b'NumberOfComponents="99999999999999999999999"'))
write("vtu_nan_point.vtu", vtu().replace(b"0 0 0 1 0 0 0 1 0", b"0 0 0 1 0 0 0 NaN 0"))
write("vtu_unknown_cell_type.vtu", vtu(types="10 200"))
write("vtu_wedge.vtu", vtu(types="10 13"))
write("vtu_missing_cells.vtu", vtu().replace(b"<Cells>", b"<Cellx>").replace(b"</Cells>", b"</Cellx>"))
write("vtu_lzma.vtu", vtu(compressor=' compressor="vtkLZMADataCompressor"'))
write("vtu_non_utf8.vtu", vtu().replace(b'<PointData>', b'<PointData>\xff\xfe'))
write("vtu_bad_base64.vtu", vtu(points_array=points_b64("!!!!" + b64(struct.pack("<I", 60) + COORDS)[4:])))
write("vtu_base64_wrong_length.vtu", vtu(points_array=points_b64(b64(struct.pack("<I", 60) + COORDS)[:-1])))
write("vtu_size_header_lies.vtu", vtu(points_array=points_b64(b64(struct.pack("<I", 10**9) + COORDS))))
write("vtu_truncated_binary.vtu", vtu(points_array=points_b64(b64(struct.pack("<I", 60) + COORDS[:40]))))
corrupt = b"\x78\x9c" + b"\x00garbage-not-deflate"
write("vtu_corrupt_zlib.vtu", vtu(compressor=ZLIB, points_array=points_b64(b64(struct.pack("<4I", 1, 60, 60, len(corrupt))) + b64(corrupt))))
good_block = zlib.compress(COORDS)
write("vtu_zlib_wrong_size.vtu", vtu(compressor=ZLIB, points_array=points_b64(b64(struct.pack("<4I", 1, 64, 64, len(good_block))) + b64(good_block))))
write("vtu_zlib_huge_blocks.vtu", vtu(compressor=ZLIB, points_array=points_b64(b64(struct.pack("<4I", 2**32 - 1, 60, 60, 10)))))
write("vtu_zlib_truncated_block.vtu", vtu(compressor=ZLIB, points_array=points_b64(b64(struct.pack("<4I", 1, 60, 60, len(good_block))) + b64(good_block[:-6]))))
write(
    "vtu_zlib_impossible_ratio.vtu",
    vtu(n_points=10**9, compressor=ZLIB, points_array=points_b64(b64(struct.pack("<4Q", 1, 12 * 10**9, 12 * 10**9, 4)) + b64(b"abcd")))
    .replace(b'header_type="UInt32"', b'header_type="UInt64"'),
)
LZ4 = ' compressor="vtkLZ4DataCompressor"'


def lz4_literals(data):
    """An LZ4 block of literals only (a valid block: one sequence, no match)."""
    n = len(data)
    if n < 15:
        return bytes([n << 4]) + data
    out = bytes([0xF0])
    n -= 15
    while n >= 255:
        out += b"\xff"
        n -= 255
    return out + bytes([n]) + data


good_lz4 = lz4_literals(COORDS)
bad_lz4 = b"\x1fA\x00\x00" + b"\x00" * 8  # one literal, then a match at offset 0
write("vtu_lz4_corrupt.vtu", vtu(compressor=LZ4, points_array=points_b64(b64(struct.pack("<4I", 1, 60, 60, len(bad_lz4))) + b64(bad_lz4))))
short_lz4 = lz4_literals(COORDS[:40])
write("vtu_lz4_short_block.vtu", vtu(compressor=LZ4, points_array=points_b64(b64(struct.pack("<4I", 1, 60, 60, len(short_lz4))) + b64(short_lz4))))
write("vtu_lz4_truncated_block.vtu", vtu(compressor=LZ4, points_array=points_b64(b64(struct.pack("<4I", 1, 60, 60, len(good_lz4))) + b64(good_lz4[:-8]))))
write(
    "vtu_lz4_impossible_ratio.vtu",
    vtu(n_points=10**9, compressor=LZ4, points_array=points_b64(b64(struct.pack("<4Q", 1, 12 * 10**9, 12 * 10**9, 4)) + b64(b"abcd")))
    .replace(b'header_type="UInt32"', b'header_type="UInt64"'),
)
# Many blocks whose sizes together (33 GB) are far more than the file could hold: refused before allocating
# for the array, not after block 0 passed its own check.
write(
    "vtu_zlib_many_blocks.vtu",
    vtu(n_points=2750 * 10**6, compressor=ZLIB, points_array=points_b64(b64(struct.pack("<3I", 3000, 11 * 10**6, 11 * 10**6) + struct.pack("<I", 10000) * 3000) + b64(b"\0" * 10000))),
)
appended_points = '<DataArray type="Float32" NumberOfComponents="3" format="appended" offset="0"/>'
write("vtu_truncated_appended.vtu", vtu(points_array=appended_points, appended=struct.pack("<I", 60) + COORDS)[: -60])
write("vtu_appended_offset_past_end.vtu", vtu(points_array=appended_points.replace('offset="0"', 'offset="99999999"'), appended=struct.pack("<I", 60) + COORDS))
write("vtu_appended_no_underscore.vtu", vtu(points_array=appended_points, appended=b"x").replace(b"\n_x", b"\nx"))
write("vtu_appended_without_section.vtu", vtu(points_array=appended_points))
write(
    "vtu_dtd_entities.vtu",
    b'<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]>\n'
    + vtu().split(b"\n", 1)[1].replace(b'Name="s"', b'Name="&lol2;"'),
)
rng = random.Random(7)
write("vtu_random.vtu", bytes(rng.randrange(256) for _ in range(512)))

# ---- OFF ----------------------------------------------------------------------------------------------
OFF = "5\n2\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n1 1 1 5\n0 1 2 3\n1 2 3 4\n"
write("off_empty.off", "")
write("off_truncated.off", OFF[: OFF.index("0 1 2 3")])
write("off_truncated_padded.off", OFF[: OFF.index("1 2 3 4")] + "1 2" + " " * 64)
write("off_negative_index.off", OFF.replace("1 2 3 4\n", "1 2 -3 4\n"))
write("off_index_out_of_range.off", OFF.replace("1 2 3 4\n", "1 2 3 5\n"))
write("off_garbage.off", OFF.replace("0 1 0 3", "0 one 0 3"))
write("off_huge_count.off", "1000000000000\n1\n0 0 0 1\n")
write("off_nan.off", OFF.replace("0 1 0 3", "0 nan 0 3"))
write("off_repeated_vertex.off", OFF.replace("1 2 3 4\n", "1 2 2 4\n"))
write("off_trailing_data.off", OFF + "5 6 7 8\n")
write("off_float_index.off", OFF.replace("1 2 3 4\n", "1 2 3.5 4\n"))

# ---- PLOT3D -------------------------------------------------------------------------------------------


def p3d_grid(dims=(2, 2, 3), values=None, fmt=">"):
    ni, nj, nk = dims
    n = ni * nj * nk
    if values is None:
        values = []
        for axis in range(3):
            for k in range(nk):
                for j in range(nj):
                    for i in range(ni):
                        values.append([i, j, k][axis] * 1.5)
    return struct.pack(fmt + "3i", *dims) + struct.pack(fmt + "%df" % (3 * n), *values)


good = p3d_grid()
write("p3d_truncated.x", good[:-7])
write("p3d_garbage.x", bytes(random.Random(11).randrange(256) for _ in range(300)))
write("p3d_empty.x", b"")
write("p3d_2d.x", struct.pack(">2i", 3, 3) + struct.pack(">18f", *range(18)))
# Two 2 x 2 x 2 zones, the second cut short (multi-grid files are read; a truncated zone is refused).
write("p3d_multigrid.x", struct.pack(">7i", 2, 2, 2, 2, 2, 2, 2) + struct.pack(">40f", *range(40)))
write("p3d_huge_dims.x", struct.pack(">3i", 2**31 - 1, 2**31 - 1, 2**31 - 1) + b"\0" * 64)
write("p3d_negative_dims.x", struct.pack(">3i", -5, 2, 2) + b"\0" * 240)
nan_values = [float(v) for v in range(36)]
nan_values[13] = float("nan")
write("p3d_nan.x", p3d_grid(values=nan_values))
write("p3d_flat.x", p3d_grid(dims=(2, 2, 1), values=[0.0] * 12))
record = struct.pack(">i", 12) + struct.pack(">3i", 2, 2, 3) + struct.pack(">i", 13)
write("p3d_bad_markers.x", record + struct.pack(">i", 144) + good[12:] + struct.pack(">i", 144))
write("p3d_q_mismatch.x", good)
write("p3d_q_mismatch.q", struct.pack(">3i", 3, 3, 3) + struct.pack(">4f", 0, 0, 0, 0) + struct.pack(">135f", *([1.0] * 135)))

# ---- Gmsh MSH -----------------------------------------------------------------------------------------
MSH_NODES = "$Nodes\n5\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n$EndNodes\n"
MSH_ELEMENTS = "$Elements\n2\n1 4 2 0 1 1 2 3 4\n2 4 2 0 1 2 3 4 5\n$EndElements\n"
MSH_VIEW = "$NodeData\n1\n\"T\"\n1\n0.0\n3\n0\n1\n5\n1 1\n2 2\n3 3\n4 4\n5 5\n$EndNodeData\n"
MSH = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n" + MSH_NODES + MSH_ELEMENTS + MSH_VIEW

write("msh_empty.msh", "")
write("msh_no_header.msh", MSH_NODES + MSH_ELEMENTS)
write("msh_version_4_0.msh", MSH.replace("2.2 0 8", "4 0 8"))
write("msh_version_3.msh", MSH.replace("2.2 0 8", "3.0 0 8"))
write("msh_bad_file_type.msh", MSH.replace("2.2 0 8", "2.2 7 8"))
write("msh_truncated_nodes.msh", MSH[: MSH.index("4 0 0 1")])
write("msh_nodes_end_early.msh", MSH.replace("4 0 0 1\n5 1 1 1\n$EndNodes", "$EndNodes\n" + "\n" * 40))
write("msh_huge_node_count.msh", MSH.replace("$Nodes\n5\n", "$Nodes\n1000000000000\n"))
write("msh_negative_node_tag.msh", MSH.replace("3 0 1 0\n", "-3 0 1 0\n"))
write("msh_missing_node.msh", MSH.replace("2 4 2 0 1 2 3 4 5", "2 4 2 0 1 2 3 4 9"))
write("msh_unknown_element_type.msh", MSH.replace("2 4 2 0 1 2 3 4 5", "2 99 2 0 1 2 3 4 5"))
write("msh_nan_coordinate.msh", MSH.replace("3 0 1 0\n", "3 0 nan 0\n"))
write("msh_duplicate_node_tag.msh", MSH.replace("3 0 1 0\n", "2 0 1 0\n"))
write("msh_elements_before_nodes.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n" + MSH_ELEMENTS + MSH_NODES)
write("msh_missing_end.msh", MSH.replace("$EndNodes\n", ""))
write("msh_only_triangles.msh", MSH.replace("1 4 2 0 1 1 2 3 4\n2 4 2 0 1 2 3 4 5", "1 2 2 0 1 1 2 3\n2 2 2 0 1 2 3 4"))
write("msh_no_elements.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n" + MSH_NODES)
write("msh_repeated_vertex.msh", MSH.replace("1 4 2 0 1 1 2 3 4", "1 4 2 0 1 1 2 2 4"))
write("msh_unclosed_section.msh", MSH + "$Comments\nhello\n")
write("msh_too_many_element_tags.msh", MSH.replace("1 4 2 0 1 1 2 3 4", "1 4 1000 0 1 1 2 3 4"))
write("msh_view_unknown_node.msh", MSH.replace("5 5\n$EndNodeData", "9 5\n$EndNodeData"))
write("msh_view_too_many_entries.msh", MSH.replace("3\n0\n1\n5\n1 1", "3\n0\n1\n6\n1 1"))
write("msh_view_duplicate_entry.msh", MSH.replace("3 3\n", "2 3\n"))
write("msh_view_no_integer_tags.msh", MSH.replace("3\n0\n1\n5\n1 1", "1\n0\n1 1"))


def msh22_binary(order="<", one=1, nodes=None, cut=None, data_size=8):
    out = b"$MeshFormat\n2.2 1 %d\n" % data_size + struct.pack(order + "i", one) + b"\n$EndMeshFormat\n"
    coords = nodes or [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)]
    out += b"$Nodes\n5\n" + b"".join(struct.pack(order + "i3d", i + 1, *p) for i, p in enumerate(coords)) + b"\n$EndNodes\n"
    out += b"$Elements\n2\n" + struct.pack(order + "3i", 4, 2, 2)
    out += struct.pack(order + "7i", 1, 0, 1, 1, 2, 3, 4) + struct.pack(order + "7i", 2, 0, 1, 2, 3, 4, 5) + b"\n$EndElements\n"
    return out if cut is None else out[:cut]


write("msh22_binary_bad_byte_order.msh", msh22_binary(one=0x01020304))
write("msh22_binary_truncated.msh", msh22_binary(cut=120))
write("msh22_binary_inf_coordinate.msh", msh22_binary(nodes=[(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, float("inf")), (1, 1, 1)]))
write("msh22_binary_huge_block.msh", msh22_binary().replace(struct.pack("<3i", 4, 2, 2), struct.pack("<3i", 4, 10**9, 2)))
write("msh22_binary_bad_data_size.msh", msh22_binary(data_size=4))


def msh41_binary(num_nodes=5, block_nodes=5, cut=None, data_size=8, entities=None):
    q = "<Q" if data_size == 8 else "<I"
    size = lambda *v: b"".join(struct.pack(q, x) for x in v)
    out = b"$MeshFormat\n4.1 1 %d\n" % data_size + struct.pack("<i", 1) + b"\n$EndMeshFormat\n"
    if entities is not None:
        out += b"$Entities\n" + size(*entities) + b"\n$EndEntities\n"
    out += b"$Nodes\n" + size(1, num_nodes, 1, 5) + struct.pack("<3i", 3, 1, 0) + size(block_nodes)
    out += size(*range(1, block_nodes + 1))
    coords = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1), (2, 2, 2)][:block_nodes]
    out += b"".join(struct.pack("<3d", *p) for p in coords) + b"\n$EndNodes\n"
    out += b"$Elements\n" + size(1, 2, 1, 2) + struct.pack("<3i", 3, 1, 4) + size(2)
    out += size(1, 1, 2, 3, 4) + size(2, 2, 3, 4, 5) + b"\n$EndElements\n"
    return out if cut is None else out[:cut]


write("msh41_binary_huge_nodes.msh", msh41_binary(num_nodes=2**40))
write("msh41_binary_block_overflow.msh", msh41_binary(block_nodes=6))
write("msh41_binary_truncated.msh", msh41_binary(cut=200))
write("msh41_binary_bad_data_size.msh", msh41_binary().replace(b"4.1 1 8", b"4.1 1 2"))
write("msh41_binary_huge_entities.msh", msh41_binary(entities=(2**40, 0, 0, 0)))
MSH41 = (
    "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 5 1 5\n3 1 0 5\n1\n2\n3\n4\n5\n"
    "0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1\n$EndNodes\n$Elements\n1 2 1 2\n3 1 4 2\n1 1 2 3 4\n2 2 3 4 5\n$EndElements\n"
)
write("msh41_ascii_count_mismatch.msh", MSH41.replace("$Nodes\n1 5 1 5\n3 1 0 5", "$Nodes\n1 6 1 6\n3 1 0 5"))
write("msh41_ascii_negative_count.msh", MSH41.replace("3 1 4 2\n", "3 1 4 -2\n"))

# ---- TetGen (x.ele is read with its sibling x.node; the .node files are not entries of their own) -------
NODE = "5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n"
ELE = "2 4 0\n1 1 2 3 4\n2 2 3 4 5\n"


def tetgen(name, node=NODE, ele=ELE):
    write(name + ".node", node)
    write(name + ".ele", ele)


tetgen("tetgen_empty", ele="")
tetgen("tetgen_empty_node", node="")
tetgen("tetgen_first_index", node=NODE.replace("1 0 0 0\n2", "5 0 0 0\n2"))
tetgen("tetgen_gap", node=NODE.replace("3 0 1 0", "4 0 1 0"))
tetgen("tetgen_out_of_range", ele=ELE.replace("2 3 4 5", "2 3 4 6"))
tetgen("tetgen_negative_index", ele=ELE.replace("2 3 4 5", "2 3 -2 5"))
tetgen("tetgen_nan", node=NODE.replace("3 0 1 0", "3 0 nan 0"))
tetgen("tetgen_huge_count", ele=ELE.replace("2 4 0", "1000000000000 4 0"))
tetgen("tetgen_2d", node="5 2 0 0\n1 0 0\n2 1 0\n3 0 1\n4 1 1\n5 2 2\n")
tetgen("tetgen_three_nodes", ele="2 3 0\n1 1 2 3\n2 2 3 4\n")
tetgen("tetgen_float_index", ele=ELE.replace("2 3 4 5", "2 3.5 4 5"))
tetgen("tetgen_repeated_vertex", ele=ELE.replace("2 3 4 5", "2 3 3 5"))
tetgen("tetgen_trailing", ele=ELE + "3 1 2 3 5\n")
tetgen("tetgen_truncated", ele=ELE[: ELE.index("2 2 3")])
tetgen("tetgen_truncated_padded", ele=ELE[: ELE.index("2 2 3")] + "# padding comment\n" * 4)
tetgen("tetgen_extra_value", ele=ELE.replace("1 1 2 3 4", "1 1 2 3 4 9"))
tetgen("tetgen_no_tets", ele="0 4 0\n")
