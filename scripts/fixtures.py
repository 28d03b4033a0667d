#!/usr/bin/env python3
"""Writes tests/fixtures/: tiny volumes in every format ocray loads, written
by independent libraries (nibabel, pynrrd, SimpleITK, pydicom), and
expected.json with what each must load as: dims, stored type, spacing, the
voxels (x fastest) and the row-major index-to-RAS+ 4x4 as the writing
library reports it (LPS converted to RAS), with nibabel's axis codes.

    python3 -m venv /tmp/fxvenv
    /tmp/fxvenv/bin/pip install numpy nibabel pynrrd SimpleITK pydicom
    /tmp/fxvenv/bin/python scripts/fixtures.py

The Rust tests (tests/formats.rs) read only the files; no Python at test
time. Rerunning rewrites the same voxels and transforms (the DICOM UIDs are
derived from fixed names; only pynrrd's date comment changes).
"""

import bz2
import json
import os
import shutil
import sys

import nibabel as nib
import nrrd
import numpy as np
import pydicom
import SimpleITK as sitk
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, generate_uid

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures")
NX, NY, NZ = 5, 4, 3
FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])  # LPS <-> RAS

expected = []


def values(dtype):
    """Distinct values of each type, x fastest: flat[i + 5 j + 20 k]."""
    n = np.arange(NX * NY * NZ)
    return {
        "u8": (n * 4 + 3).astype(np.uint8),
        "i8": (n * 4 - 120).astype(np.int8),
        "u16": (n * 1000 + 7).astype(np.uint16),
        "i16": (n * 37 - 1000).astype(np.int16),
        "f32": (n * 0.25 - 3.5).astype(np.float32),
    }[dtype]


def ijk(flat):
    """The (i, j, k)-indexed array of a flat x-fastest list."""
    return flat.reshape((NZ, NY, NX)).transpose(2, 1, 0)


def record(name, flat, stored, spacing, affine, dims=(NX, NY, NZ), **extra):
    """One expected.json entry; `affine` None where the file states none."""
    entry = {
        "file": name,
        "dims": list(dims),
        "dtype": stored,
        "spacing": [float(s) for s in spacing],
        "voxels": [float(v) if stored == "f32" else int(v) for v in np.asarray(flat).ravel()],
        "affine": None if affine is None else np.asarray(affine, dtype=float).tolist(),
        "code": None if affine is None else "".join(nib.aff2axcodes(affine)),
    }
    entry.update(extra)
    expected.append(entry)


def path(name):
    return os.path.join(OUT, name)


def rotation(axis, degrees):
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    m = np.eye(3)
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def affine_of(lin, origin):
    a = np.eye(4)
    a[:3, :3] = lin
    a[:3, 3] = origin
    return a


# ------------------------------------------------------------------ NIfTI


def nifti():
    sag = affine_of(np.array([[0, 0, 2.5], [1.5, 0, 0], [0, -1.25, 0]]), [10, -20, 30])
    # sform (code 2) differs from the qform (code 1): the sform wins.
    img = nib.Nifti1Image(ijk(values("i16")), None)
    img.set_qform(np.diag([3.0, 3.0, 3.0, 1.0]), code=1)
    img.set_sform(sag, code=2)
    nib.save(img, path("nifti1_sform_i16.nii"))

    # qform only: an oblique rotation (non-trivial quaternion).
    rot = affine_of(rotation(2, 30) @ rotation(0, 20) @ np.diag([1.2, 0.8, 2.0]), [-5.5, 7.25, 12])
    img = nib.Nifti1Image(ijk(values("u8")), None)
    img.set_qform(rot, code=1)
    img.set_sform(None, code=0)
    nib.save(img, path("nifti1_qform_u8.nii.gz"))

    # qfac -1: a left-handed qform (k flipped).
    flip = affine_of(rotation(1, 15) @ np.diag([0.9, 1.1, -1.7]), [1, 2, 3])
    img = nib.Nifti1Image(ijk(values("u16")), None)
    img.set_qform(flip, code=1)
    img.set_sform(None, code=0)
    nib.save(img, path("nifti1_qfac_u16.nii"))
    assert img.header["pixdim"][0] == -1

    # A .hdr/.img pair (magic ni1), and a gzipped pair.
    pair = nib.Nifti1Pair(ijk(values("f32")), affine_of(np.diag([2.0, 3.0, 4.0]), [-1, -2, -3]))
    nib.save(pair, path("nifti1_pair_f32.img"))
    nib.save(pair, path("nifti1_pairgz_f32.img.gz"))

    # NIfTI-2 (540-byte header, 64-bit dims, f64 fields).
    n2 = nib.Nifti2Image(ijk(values("i16")), sag)
    nib.save(n2, path("nifti2_i16.nii"))

    # 4-D: three frames of 5x4x3.
    frames = np.stack([ijk(values("u8")) + 1 * t for t in range(3)], axis=3).astype(np.uint8)
    nib.save(nib.Nifti1Image(frames, np.diag([1.5, 1.5, 1.5, 1.0])), path("nifti1_4d_u8.nii"))

    # No transform codes at all: NIfTI's method 1 (pixdim alone); nibabel
    # would report its Analyze-style centred, x-flipped base affine here.
    img = nib.Nifti1Image(ijk(values("u8")), None)
    img.header.set_zooms((0.5, 0.75, 1.25))
    img.set_qform(None, code=0)
    img.set_sform(None, code=0)
    nib.save(img, path("nifti1_nocode_u8.nii"))

    for name, stored in [
        ("nifti1_sform_i16.nii", "i16"),
        ("nifti1_qform_u8.nii.gz", "u8"),
        ("nifti1_qfac_u16.nii", "u16"),
        ("nifti1_pair_f32.hdr", "f32"),
        ("nifti1_pair_f32.img", "f32"),
        ("nifti1_pairgz_f32.hdr.gz", "f32"),
        ("nifti2_i16.nii", "i16"),
    ]:
        back = nib.load(path(name))
        flat = np.asarray(back.dataobj).transpose(2, 1, 0).ravel()
        assert np.array_equal(flat, values(stored))
        record(name, flat, stored, back.header.get_zooms()[:3], back.affine)
    back = nib.load(path("nifti1_4d_u8.nii"))
    data = np.asarray(back.dataobj)
    for t in range(3):
        flat = data[..., t].transpose(2, 1, 0).ravel()
        record("nifti1_4d_u8.nii", flat, "u8", back.header.get_zooms()[:3], back.affine, frame=t, frames=3)
    back = nib.load(path("nifti1_nocode_u8.nii"))
    assert back.header["sform_code"] == 0 and back.header["qform_code"] == 0
    zooms = back.header.get_zooms()[:3]
    record("nifti1_nocode_u8.nii", values("u8"), "u8", zooms, np.diag(list(zooms) + [1.0]))


# ------------------------------------------------------------------- NRRD


def nrrd_files():
    dirs = np.array([[0.0, 1.5, 0.0], [0.0, 0.0, -2.0], [0.75, 0.0, 0.1]])  # rows: axes
    origin = np.array([-12.0, 34.5, 6.25])

    def lin_affine(space):
        a = affine_of(dirs.T, origin)
        return FLIP @ a if space == "left-posterior-superior" else a

    cases = [
        ("nrrd_raw_u16_lps.nrrd", "u16", "raw", "left-posterior-superior"),
        ("nrrd_gzip_f32_ras.nrrd", "f32", "gzip", "right-anterior-superior"),
        ("nrrd_bzip2_i16_lps.nrrd", "i16", "bzip2", "left-posterior-superior"),
        ("nrrd_ascii_i16.nrrd", "i16", "ascii", None),
        ("nrrd_ascii_f32.nrrd", "f32", "ascii", None),
    ]
    for name, stored, enc, space in cases:
        header = {"encoding": enc, "endian": "big" if stored == "u16" else "little"}
        if space:
            header.update({"space": space, "space directions": dirs, "space origin": origin})
        else:
            header["spacings"] = [0.5, 0.6, 0.7]
        nrrd.write(path(name), ijk(values(stored)), header)
        data, hdr = nrrd.read(path(name))
        flat = data.transpose(2, 1, 0).ravel()
        assert np.array_equal(flat, values(stored))
        if space:
            d = np.asarray(hdr["space directions"], dtype=float)
            a = affine_of(d.T, np.asarray(hdr["space origin"], dtype=float))
            if hdr["space"] == "left-posterior-superior":
                a = FLIP @ a
            assert np.allclose(a, lin_affine(space))
            record(name, flat, stored, np.linalg.norm(d, axis=1), a)
        else:
            record(name, flat, stored, hdr["spacings"], None)

    # Detached multi-file headers (pynrrd cannot write these): one raw
    # file per z slice, named in a LIST and by a pattern.
    v = values("u16")
    for k in range(NZ):
        v[k * NX * NY : (k + 1) * NX * NY].astype("<u2").tofile(path(f"nrrd_slice{k:03d}.raw"))
    common = (
        "NRRD0004\ntype: unsigned short\ndimension: 3\nsizes: 5 4 3\nencoding: raw\nendian: little\n"
        "space: left-anterior-superior\nspace directions: (2,0,0) (0,3,0) (0,0,4)\nspace origin: (1,2,3)\n"
    )
    with open(path("nrrd_list.nhdr"), "w") as f:
        f.write(common + "data file: LIST\n" + "".join(f"nrrd_slice{k:03d}.raw\n" for k in range(NZ)))
    with open(path("nrrd_pattern.nhdr"), "w") as f:
        f.write(common + "data file: nrrd_slice%03d.raw 0 2 1 2\n")
    las = np.diag([-1.0, 1.0, 1.0, 1.0]) @ affine_of(np.diag([2.0, 3.0, 4.0]), [1, 2, 3])
    record("nrrd_list.nhdr", v, "u16", [2, 3, 4], las)
    record("nrrd_pattern.nhdr", v, "u16", [2, 3, 4], las)


# -------------------------------------------------------------- MetaImage


def metaimage():
    direction = (rotation(0, 90) @ rotation(2, 10)).ravel().tolist()  # row-major
    spacing = (0.7, 1.3, 2.1)
    origin = (4.5, -3.25, 100.0)

    def write(name, stored, compress):
        pix = {"u8": sitk.sitkUInt8, "i8": sitk.sitkInt8, "u16": sitk.sitkUInt16, "i16": sitk.sitkInt16}
        img = sitk.GetImageFromArray(values(stored).reshape((NZ, NY, NX)))
        if stored in pix:
            img = sitk.Cast(img, pix[stored])
        img.SetSpacing(spacing)
        img.SetOrigin(origin)
        img.SetDirection(direction)
        sitk.WriteImage(img, path(name), compress)

    def check(name, stored, affine_from=None):
        img = sitk.ReadImage(path(affine_from or name))
        flat = sitk.GetArrayFromImage(img).ravel()
        got = "i16" if stored == "i8" else stored
        assert np.array_equal(flat, values(stored))
        d = np.array(img.GetDirection()).reshape(3, 3)  # ITK: columns are axes
        lps = affine_of(d @ np.diag(img.GetSpacing()), img.GetOrigin())
        record(name, flat, got, img.GetSpacing(), FLIP @ lps)

    write("mi_raw_i16.mha", "i16", False)
    write("mi_zlib_f32.mha", "f32", True)
    write("mi_u16.mhd", "u16", False)
    write("mi_char.mha", "i8", False)
    for name, stored in [("mi_raw_i16.mha", "i16"), ("mi_zlib_f32.mha", "f32"), ("mi_u16.mhd", "u16"),
                         ("mi_char.mha", "i8")]:
        check(name, stored)

    # Hand-written: a LIST of big-endian slices (SimpleITK reads it back).
    v = values("i16")
    for k in range(NZ):
        v[k * NX * NY : (k + 1) * NX * NY].astype(">i2").tofile(path(f"mi_slice{k}.raw"))
    with open(path("mi_list.mhd"), "w") as f:
        f.write(
            "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = True\n"
            "TransformMatrix = " + " ".join(repr(x) for x in direction) + "\n"
            "Offset = 4.5 -3.25 100\nElementSpacing = 0.7 1.3 2.1\nDimSize = 5 4 3\n"
            "ElementType = MET_SHORT\nElementDataFile = LIST\n" + "".join(f"mi_slice{k}.raw\n" for k in range(NZ))
        )
    check("mi_list.mhd", "i16")


# ------------------------------------------------------------------ DICOM


def dicom():
    folder = path("dicom_sag")
    shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder)
    series = generate_uid(entropy_srcs=["ocray fixtures", "series"])
    iop = [0.0, 1.0, 0.0, 0.0, 0.0, -1.0]  # sagittal: rows go anterior, columns inferior
    spacing = [1.25, 0.75]  # between rows, between columns
    v = values("i16")
    # File names run against the InstanceNumber, and the positions run
    # right to left, so order and direction both matter.
    for k in range(NZ):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.4"
        meta.MediaStorageSOPInstanceUID = generate_uid(entropy_srcs=["ocray fixtures", f"slice {k}"])
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID = meta.MediaStorageSOPClassUID
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.Modality = "MR"
        ds.SeriesInstanceUID = series
        ds.InstanceNumber = k + 1
        ds.ImageOrientationPatient = iop
        ds.ImagePositionPatient = [20.0 - 2.5 * k, -30.0, 40.0]
        ds.PixelSpacing = spacing
        ds.SliceThickness = 2.5
        ds.Rows, ds.Columns = NY, NX
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit = 16, 16, 15
        ds.PixelRepresentation = 1
        ds.PixelData = v[k * NX * NY : (k + 1) * NX * NY].astype("<i2").tobytes()
        ds.save_as(os.path.join(folder, f"im{NZ - k}.dcm"), enforce_file_format=True)
    # The transform from what pydicom reads back.
    slices = sorted((pydicom.dcmread(os.path.join(folder, f)) for f in os.listdir(folder)),
                    key=lambda d: int(d.InstanceNumber))
    row = np.array(slices[0].ImageOrientationPatient[:3], dtype=float)
    col = np.array(slices[0].ImageOrientationPatient[3:], dtype=float)
    first = np.array(slices[0].ImagePositionPatient, dtype=float)
    last = np.array(slices[-1].ImagePositionPatient, dtype=float)
    dr, dc = (float(x) for x in slices[0].PixelSpacing)
    step = (last - first) / (len(slices) - 1)
    lps = affine_of(np.column_stack([row * dc, col * dr, step]), first)
    flat = np.concatenate([d.pixel_array.ravel() for d in slices])
    assert np.array_equal(flat, v)
    record("dicom_sag", flat, "i16", [dc, dr, np.linalg.norm(step)], FLIP @ lps)


def main():
    os.makedirs(OUT, exist_ok=True)
    nifti()
    nrrd_files()
    metaimage()
    dicom()
    with open(path("expected.json"), "w") as f:
        json.dump({"writers": {"nibabel": nib.__version__, "pynrrd": nrrd.__version__,
                               "SimpleITK": sitk.Version_VersionString(), "pydicom": pydicom.__version__},
                   "cases": expected}, f, indent=1)
        f.write("\n")
    total = sum(os.path.getsize(os.path.join(d, x)) for d, _, fs in os.walk(OUT) for x in fs)
    print(f"{len(expected)} cases, {total} bytes in {OUT}", file=sys.stderr)


if __name__ == "__main__":
    main()
