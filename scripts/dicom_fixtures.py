#!/usr/bin/env python3
"""Writes tests/fixtures/dicom/: small DICOM files and folders written by
pydicom (Enhanced and classic multi-frame, RLE and JPEG 2000 compression,
files without preamble or meta group, a DICOMDIR folder, two series in one
folder, uneven spacing, palette colour), and expected.json with what each
must load as: dims, stored type, spacing, scaling, the voxels (x fastest)
and the row-major index-to-RAS+ 4x4, all from what pydicom reads back.

    /tmp/fxvenv/bin/pip install numpy pydicom pylibjpeg pylibjpeg-openjpeg
    /tmp/fxvenv/bin/python scripts/dicom_fixtures.py

The Rust tests (tests/dicom.rs) read only the files. UIDs derive from fixed
names, so rerunning rewrites the same files.
"""

import json
import os
import shutil
import sys

import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.fileset import FileSet
from pydicom.sequence import Sequence
from pydicom.uid import (
    ExplicitVRLittleEndian,
    ImplicitVRLittleEndian,
    JPEG2000Lossless,
    JPEGBaseline8Bit,
    RLELossless,
    generate_uid,
)

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures", "dicom")
NX, NY = 6, 5  # columns, rows
FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])  # LPS <-> RAS
MR = "1.2.840.10008.5.1.4.1.1.4"
ENHANCED_MR = "1.2.840.10008.5.1.4.1.1.4.1"

expected = []


def uid(*names):
    return generate_uid(entropy_srcs=["ocray dicom fixtures", *names])


def path(*parts):
    return os.path.join(OUT, *parts)


def image(ds, bits=16, stored=None, signed=False, photometric="MONOCHROME2"):
    ds.Rows, ds.Columns = NY, NX
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = photometric
    ds.BitsAllocated = bits
    ds.BitsStored = stored or bits
    ds.HighBit = ds.BitsStored - 1
    ds.PixelRepresentation = 1 if signed else 0


def base(name, series, sop_class=MR, syntax=ExplicitVRLittleEndian):
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = sop_class
    meta.MediaStorageSOPInstanceUID = uid(name)
    meta.TransferSyntaxUID = syntax
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = sop_class
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "MR"
    ds.PatientName = "Fixture^DICOM"
    ds.PatientID = "ocray"
    ds.StudyInstanceUID = uid("study")
    ds.SeriesInstanceUID = series
    ds.SeriesNumber = 1
    # What a DICOMDIR's study and series records need.
    ds.StudyDate, ds.StudyTime, ds.StudyID, ds.AccessionNumber = "20260101", "120000", "1", ""
    ds.ReferringPhysicianName = ""
    return ds


def pixels(k, dtype, scale=37, offset=0):
    """Distinct values per slice k (x fastest)."""
    n = np.arange(NX * NY) + k * NX * NY
    return (n * scale + offset).astype(dtype).reshape(NY, NX)


def affine(row, col, spacing, first, step):
    """Index-to-RAS+ from LPS direction cosines, spacing and positions."""
    dr, dc = spacing
    m = np.eye(4)
    m[:3, 0] = np.asarray(row) * dc
    m[:3, 1] = np.asarray(col) * dr
    m[:3, 2] = step
    m[:3, 3] = first
    return (FLIP @ m).tolist()


def series_case(name, datasets, dtype, opts=None, warn=None, scaling=None):
    """Expected values of a series read back by pydicom: slices ordered
    along the normal (row x column), positions first to last."""
    opts = opts or {}
    back = [pydicom.dcmread(d) if isinstance(d, str) else d for d in datasets]
    iop = np.array(back[0].ImageOrientationPatient, dtype=float)
    normal = np.cross(iop[:3], iop[3:])
    back.sort(key=lambda d: float(np.dot(np.array(d.ImagePositionPatient, dtype=float), normal)))
    pos = [np.array(d.ImagePositionPatient, dtype=float) for d in back]
    step = (pos[-1] - pos[0]) / (len(back) - 1)
    gaps = [np.linalg.norm(b - a) for a, b in zip(pos, pos[1:])]
    spacing = [float(x) for x in back[0].PixelSpacing]
    flat = np.concatenate([d.pixel_array.ravel() for d in back])
    expected.append({
        "file": name,
        "opts": opts,
        "dims": [NX, NY, len(back)],
        "dtype": dtype,
        "spacing": [spacing[1], spacing[0], float(np.mean(gaps))],
        "scaling": scaling,
        "voxels": [int(v) for v in flat],
        "affine": affine(iop[:3], iop[3:], spacing, pos[0], step),
        "warning": warn,
    })


def save(ds, *parts, **kw):
    os.makedirs(os.path.dirname(path(*parts)), exist_ok=True)
    ds.save_as(path(*parts), enforce_file_format=kw.get("enforce", True))
    return path(*parts)


AXIAL = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
SPACING = [0.8, 0.6]  # between rows, between columns


def slice_series(folder, name, n, z, dtype="<u2", series=None, description=None, syntax=ExplicitVRLittleEndian,
                 signed=False, rescale=None, order=None):
    """Single-frame slices at heights z[k]; file names run against the
    InstanceNumber (`order` permutes the instance numbers)."""
    series = series or uid(name, "series")
    files = []
    for k in range(n):
        ds = base(f"{name} {k}", series, syntax=ExplicitVRLittleEndian)
        if description:
            ds.SeriesDescription = description
        inst = (order[k] if order else k) + 1
        ds.InstanceNumber = inst
        ds.ImageOrientationPatient = AXIAL
        ds.ImagePositionPatient = [-10.0, 20.0, z[k]]
        ds.PixelSpacing = SPACING
        ds.SliceThickness = 2.0
        if rescale:
            ds.RescaleSlope, ds.RescaleIntercept = rescale
        image(ds, signed=signed)
        ds.PixelData = pixels(k, dtype, offset=-500 if signed else 3).tobytes()
        if syntax == RLELossless:
            ds.compress(RLELossless)
        files.append(save(ds, folder, f"im{n - inst + 1:03d}.dcm"))
    return files


def enhanced():
    """Enhanced MR, 4 frames out of position order, 12 bits in 16, the
    geometry and rescale in the functional groups."""
    ds = base("enhanced", uid("enhanced series"), sop_class=ENHANCED_MR)
    ds.InstanceNumber = 1
    image(ds, bits=16, stored=12)
    heights = [0.0, 3.0, 1.5, 4.5]
    ds.NumberOfFrames = len(heights)
    shared = Dataset()
    po = Dataset()
    po.ImageOrientationPatient = [0.0, 1.0, 0.0, 0.0, 0.0, -1.0]  # sagittal
    shared.PlaneOrientationSequence = Sequence([po])
    pm = Dataset()
    pm.PixelSpacing = [1.25, 0.5]
    pm.SliceThickness = 1.5
    shared.PixelMeasuresSequence = Sequence([pm])
    pv = Dataset()
    pv.RescaleSlope, pv.RescaleIntercept, pv.RescaleType = 2, -100, "US"
    shared.PixelValueTransformationSequence = Sequence([pv])
    ds.SharedFunctionalGroupsSequence = Sequence([shared])
    frames = []
    for h in heights:
        fg = Dataset()
        pp = Dataset()
        pp.ImagePositionPatient = [12.0 - h, -3.0, 7.0]  # along the normal (-1, 0, 0)
        fg.PlanePositionSequence = Sequence([pp])
        frames.append(fg)
    ds.PerFrameFunctionalGroupsSequence = Sequence(frames)
    data = np.stack([pixels(k, "<u2", scale=31, offset=5) % 4096 for k in range(len(heights))])
    ds.PixelData = data.tobytes()
    f = save(ds, "enhanced_mr.dcm")
    back = pydicom.dcmread(f)
    arr = back.pixel_array
    iop = np.array(shared.PlaneOrientationSequence[0].ImageOrientationPatient, dtype=float)
    normal = np.cross(iop[:3], iop[3:])
    pos = [np.array(fg.PlanePositionSequence[0].ImagePositionPatient, dtype=float)
           for fg in back.PerFrameFunctionalGroupsSequence]
    order = sorted(range(len(pos)), key=lambda i: float(np.dot(pos[i], normal)))
    step = (pos[order[-1]] - pos[order[0]]) / (len(pos) - 1)
    expected.append({
        "file": "enhanced_mr.dcm", "opts": {}, "dims": [NX, NY, len(pos)], "dtype": "u16",
        "spacing": [0.5, 1.25, 1.5], "scaling": [2.0, -100.0],
        "voxels": [int(v) for v in np.concatenate([arr[i].ravel() for i in order])],
        "affine": affine(iop[:3], iop[3:], [1.25, 0.5], pos[order[0]], step), "warning": None,
    })


def classic_multiframe():
    """A classic multi-frame (NumberOfFrames 3, one ImagePositionPatient):
    frames spaced by SpacingBetweenSlices, with a warning."""
    ds = base("classic", uid("classic series"))
    ds.InstanceNumber = 1
    ds.ImageOrientationPatient = AXIAL
    ds.ImagePositionPatient = [1.0, 2.0, 3.0]
    ds.PixelSpacing = SPACING
    ds.SliceThickness = 1.0
    ds.SpacingBetweenSlices = 2.5
    ds.NumberOfFrames = 3
    image(ds, bits=8)
    ds.PixelData = np.stack([pixels(k, "u1", scale=7) for k in range(3)]).tobytes()
    f = save(ds, "classic_mf.dcm")
    back = pydicom.dcmread(f)
    expected.append({
        "file": "classic_mf.dcm", "opts": {}, "dims": [NX, NY, 3], "dtype": "u8", "spacing": [0.6, 0.8, 2.5],
        "scaling": None, "voxels": [int(v) for v in back.pixel_array.ravel()],
        "affine": affine(AXIAL[:3], AXIAL[3:], SPACING, [1.0, 2.0, 3.0], [0.0, 0.0, 2.5]),
        "warning": "SpacingBetweenSlices",
    })


def single(name, ds_fn, case_name=None, enforce=True):
    ds = ds_fn()
    f = save(ds, name, enforce=enforce)
    return f


def plain_slice(name, syntax=ExplicitVRLittleEndian, signed=True):
    ds = base(name, uid(name, "series"), syntax=syntax)
    ds.InstanceNumber = 1
    ds.ImageOrientationPatient = AXIAL
    ds.ImagePositionPatient = [5.0, 6.0, 7.0]
    ds.PixelSpacing = SPACING
    ds.SliceThickness = 3.0
    ds.RescaleSlope, ds.RescaleIntercept = 1, -1024
    image(ds, signed=signed)
    ds.PixelData = pixels(0, "<i2" if signed else "<u2", offset=-700 if signed else 9).tobytes()
    return ds


def one_slice_case(name, f, dtype, scaling):
    back = pydicom.dcmread(f, force=True)
    if "TransferSyntaxUID" not in back.file_meta:
        back.file_meta.TransferSyntaxUID = ImplicitVRLittleEndian
    expected.append({
        "file": name, "opts": {}, "dims": [int(back.Columns), int(back.Rows), 1], "dtype": dtype, "spacing": [0.6, 0.8, 3.0],
        "scaling": scaling, "voxels": [int(v) for v in back.pixel_array.ravel()],
        "affine": affine(AXIAL[:3], AXIAL[3:], SPACING, [5.0, 6.0, 7.0], [0.0, 0.0, 3.0]), "warning": None,
    })


def main():
    shutil.rmtree(OUT, ignore_errors=True)
    os.makedirs(OUT)
    enhanced()
    classic_multiframe()
    # RLE series, signed 16 with rescale; instance numbers follow height.
    files = slice_series("rle", "rle", 3, [10.0, 12.0, 14.0], dtype="<i2", signed=True, rescale=(1, -1024),
                         syntax=RLELossless)
    series_case("rle", files, "i16", scaling=[1.0, -1024.0])
    # JPEG 2000 lossless (pylibjpeg-openjpeg's encoder), unsigned 16.
    # (openjpeg wants a tile of at least 32x32 for its default resolutions.)
    ds = plain_slice("j2k", signed=False)
    ds.Rows = ds.Columns = 32
    ds.PixelData = ((np.arange(32 * 32) * 61 + 9) % 65536).astype("<u2").tobytes()
    ds.compress(JPEG2000Lossless)
    one_slice_case("j2k.dcm", save(ds, "j2k.dcm"), "u16", [1.0, -1024.0])
    # JPEG baseline, 8-bit (lossy): Pillow's libjpeg encodes, pydicom
    # decodes with Pillow; another decoder's IDCT may round differently, so
    # the case carries a tolerance.
    from io import BytesIO
    from PIL import Image
    from pydicom.encaps import encapsulate
    ds = plain_slice("jpeg", syntax=JPEGBaseline8Bit, signed=False)
    ds.Rows = ds.Columns = 32
    ds.BitsAllocated, ds.BitsStored, ds.HighBit = 8, 8, 7
    grey = (np.add.outer(np.arange(32), np.arange(32)) * 4).astype(np.uint8)
    buf = BytesIO()
    Image.fromarray(grey, "L").save(buf, format="JPEG", quality=95)
    ds.PixelData = encapsulate([buf.getvalue()])
    ds["PixelData"].VR = "OB"
    one_slice_case("jpeg.dcm", save(ds, "jpeg.dcm"), "u8", [1.0, -1024.0])
    expected[-1]["tolerance"] = 2
    # No preamble nor 'DICM' (pydicom writes the meta group at byte 0).
    ds = plain_slice("nopreamble")
    ds.preamble = None
    one_slice_case("nopreamble.dcm", save(ds, "nopreamble.dcm", enforce=False), "i16", [1.0, -1024.0])
    # A bare data set: no preamble, no meta group, Implicit VR.
    ds = plain_slice("bare")
    ds.preamble = None
    del ds.file_meta
    with open(path("bare.dcm"), "wb") as fp:
        pydicom.dcmwrite(fp, ds, enforce_file_format=False, implicit_vr=True, little_endian=True)
    one_slice_case("bare.dcm", path("bare.dcm"), "i16", [1.0, -1024.0])
    # A DICOMDIR folder (pydicom's FileSet names the files itself).
    staging = slice_series("_staging", "dicomdir", 3, [0.0, 1.0, 2.0])
    fs = FileSet()
    for f in staging:
        fs.add(f)
    fs.write(path("dicomdir"))
    shutil.rmtree(path("_staging"))
    dd = [os.path.join(r, x) for r, _, xs in os.walk(path("dicomdir")) for x in xs if x != "DICOMDIR"]
    series_case("dicomdir", dd, "u16")
    # Two series in one folder.
    a = slice_series("two_series", "series a", 2, [0.0, 2.0], series=uid("series a"), description="axial A")
    for f in a:
        os.rename(f, f.replace("im", "a_im"))
    b = slice_series("two_series", "series b", 3, [0.0, 1.0, 2.0], series=uid("series b"), description="axial B")
    series_case("two_series", [f.replace("im", "a_im") for f in a], "u16", opts={"series": uid("series a")})
    series_case("two_series", b, "u16", opts={"series": uid("series b")})
    # Uneven gaps (2, 2, 3 mm): refused, loaded with allow_uneven.
    files = slice_series("uneven", "uneven", 4, [0.0, 2.0, 4.0, 7.0])
    series_case("uneven", files, "u16", opts={"allow_uneven": True}, warn="uneven slice spacing")
    # Palette colour: refused.
    ds = plain_slice("palette", signed=False)
    ds.PhotometricInterpretation = "PALETTE COLOR"
    save(ds, "palette.dcm")
    with open(path("expected.json"), "w") as f:
        json.dump({"writer": {"pydicom": pydicom.__version__}, "series_a": uid("series a"),
                   "series_b": uid("series b"), "cases": expected}, f, indent=1)
        f.write("\n")
    total = sum(os.path.getsize(os.path.join(d, x)) for d, _, fs_ in os.walk(OUT) for x in fs_)
    print(f"{len(expected)} cases, {total} bytes in {OUT}", file=sys.stderr)


if __name__ == "__main__":
    main()
