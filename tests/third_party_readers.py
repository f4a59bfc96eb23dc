#!/usr/bin/python3
"""Reads colonray's exported meshes with third-party readers and prints what they saw.

Run by tests/test_mesh_attributes_export.cpp with Debian's /usr/bin/python3:

    third_party_readers.py FILE...

and prints one JSON object {FILE: {...}} on stdout, which the C++ test compares with the
mesh it wrote. Readers:

  .vtp  vtkXMLPolyDataReader (VTK 9, python3-vtk9): points, polygons, point-data arrays
        (name, type, components, values), the active normals/scalars and the FieldData
        string "SPACE" that 3D Slicer reads.
  .ply  vtkPLYReader for points, normals, faces and header comments (Slicer looks for
        SPACE=LPS there). vtkPLYReader does not see custom vertex properties, so the
        vertex element is also parsed here from the header and the raw data (binary
        little-endian or ASCII) with the standard library, independently of OpenMesh.
  .stl  vtkSTLReader: the header Slicer reads SPACE from, and each triangle's corners.
  .obj  vtkOBJReader: points, normals, polygons and the leading comment.

python3-vtk9 is a declared dependency (scripts/lib/common.sh): without it this script
fails (exit status 2) and so does the test; it never skips.
"""

import json
import struct
import sys

try:
    import vtk
except ImportError as error:
    print(f"third_party_readers.py: cannot import VTK ({error}); install python3-vtk9",
          file=sys.stderr)
    sys.exit(2)


def data_array(array):
    n = array.GetNumberOfTuples()
    c = array.GetNumberOfComponents()
    return {
        "type": array.GetDataTypeAsString(),
        "components": c,
        "values": [array.GetComponent(i, k) for i in range(n) for k in range(c)],
    }


def polygons(poly):
    cells = []
    for i in range(poly.GetNumberOfCells()):
        ids = poly.GetCell(i).GetPointIds()
        cells.append([ids.GetId(k) for k in range(ids.GetNumberOfIds())])
    return cells


def points(poly):
    p = poly.GetPoints()
    if p is None:
        return {"type": "none", "values": []}
    return {
        "type": p.GetData().GetDataTypeAsString(),
        "values": [x for i in range(p.GetNumberOfPoints()) for x in p.GetPoint(i)],
    }


def read_vtp(path):
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(path)
    reader.Update()
    if reader.GetErrorCode() != 0:
        raise RuntimeError(f"vtkXMLPolyDataReader failed on {path}")
    poly = reader.GetOutput()
    pd = poly.GetPointData()
    arrays = {}
    for i in range(pd.GetNumberOfArrays()):
        a = pd.GetArray(i)
        arrays[a.GetName()] = data_array(a)
    field = {}
    fd = poly.GetFieldData()
    for i in range(fd.GetNumberOfArrays()):
        a = fd.GetAbstractArray(i)
        if isinstance(a, vtk.vtkStringArray):
            field[a.GetName()] = [a.GetValue(k) for k in range(a.GetNumberOfValues())]
    return {
        "points": points(poly),
        "polygons": polygons(poly),
        "point_data": arrays,
        "normals": pd.GetNormals().GetName() if pd.GetNormals() else None,
        "scalars": pd.GetScalars().GetName() if pd.GetScalars() else None,
        "field_strings": field,
    }


PLY_TYPES = {
    "char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
    "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
    "float": "f", "float32": "f", "double": "d", "float64": "d",
}


def parse_ply_vertices(path):
    """The vertex element of a PLY file: {property: (type, [values])}, in file order."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    fmt = header[1].split()[1]
    comments = [line[len("comment "):] for line in header if line.startswith("comment ")]
    vertex_count, props, element = 0, [], None
    for line in header:
        words = line.split()
        if words[:1] == ["element"]:
            element = words[1]
            if element == "vertex":
                vertex_count = int(words[2])
        elif words[:1] == ["property"] and element == "vertex":
            if words[1] == "list":
                raise RuntimeError("list properties on vertices are not expected")
            props.append((words[2], words[1]))
    values = {name: (ptype, []) for name, ptype in props}
    if fmt == "ascii":
        lines = data[end:].decode("ascii").splitlines()
        for i in range(vertex_count):
            words = lines[i].split()
            for (name, ptype), word in zip(props, words):
                code = PLY_TYPES[ptype]
                if code == "f":  # a float32 property holds the float32 nearest to the text
                    values[name][1].append(struct.unpack("<f", struct.pack("<f", float(word)))[0])
                elif code == "d":
                    values[name][1].append(float(word))
                else:
                    values[name][1].append(int(word))
    elif fmt == "binary_little_endian":
        record = struct.Struct("<" + "".join(PLY_TYPES[t] for _, t in props))
        offset = end
        for _ in range(vertex_count):
            for (name, _), v in zip(props, record.unpack_from(data, offset)):
                values[name][1].append(v)
            offset += record.size
    else:
        raise RuntimeError(f"unexpected PLY format {fmt}")
    return {"format": fmt, "comments": comments,
            "properties": [{"name": n, "type": t, "values": values[n][1]} for n, t in props]}


def read_ply(path):
    reader = vtk.vtkPLYReader()
    reader.SetFileName(path)
    reader.Update()
    poly = reader.GetOutput()
    normals = poly.GetPointData().GetNormals()
    comments = reader.GetComments()
    return {
        "vtk_points": points(poly),
        "vtk_normals": data_array(normals) if normals else None,
        "vtk_polygons": polygons(poly),
        "vtk_comments": [comments.GetValue(i) for i in range(comments.GetNumberOfValues())],
        "vertex_element": parse_ply_vertices(path),
    }


def read_stl(path):
    reader = vtk.vtkSTLReader()
    reader.SetFileName(path)
    reader.Update()
    poly = reader.GetOutput()
    corners = []
    for i in range(poly.GetNumberOfCells()):
        ids = poly.GetCell(i).GetPointIds()
        corners.append([x for k in range(ids.GetNumberOfIds()) for x in poly.GetPoint(ids.GetId(k))])
    return {"header": reader.GetHeader() or "", "triangles": corners}


def read_obj(path):
    reader = vtk.vtkOBJReader()
    reader.SetFileName(path)
    reader.Update()
    poly = reader.GetOutput()
    normals = poly.GetPointData().GetNormals()
    return {
        "comment": reader.GetComment() or "",
        "points": points(poly),
        "normals": data_array(normals) if normals else None,
        "polygons": polygons(poly),
    }


def main(paths):
    readers = {".vtp": read_vtp, ".ply": read_ply, ".stl": read_stl, ".obj": read_obj}
    out = {}
    for path in paths:
        ext = path[path.rfind("."):].lower()
        if ext not in readers:
            print(f"third_party_readers.py: no reader for {path}", file=sys.stderr)
            return 1
        out[path] = readers[ext](path)
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
