#!/usr/bin/env python3
"""Writes tests/fixtures/anatomy/: 10x8x6 u8 volumes, zero except a block at
the patient's left-anterior-superior corner, in NIfTI (nibabel), NRRD
(pynrrd) and DICOM series (pydicom), each in several index orders: RAS,
LPS, left-handed and permuted ones. Where the block lies in index space is
decided here from the affine the writing library is given (and, for
NIfTI, the one nibabel reports back), so the Rust test (tests/anatomy.rs)
checks ocray's reading of each file's orientation against an independent
writer: the block must appear in the image corner 3D Slicer shows it in.

    python3 -m venv /tmp/fxvenv
    /tmp/fxvenv/bin/pip install numpy nibabel pynrrd pydicom
    /tmp/fxvenv/bin/python scripts/anatomy_fixtures.py
"""

import json
import os
import shutil

import nibabel as nib
import nrrd
import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, generate_uid

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures", "anatomy")
DIMS = (10, 8, 6)
LAS = np.array([-1.0, 1.0, 1.0])
FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])  # LPS <-> RAS
cases = []


def marker(ras_affine):
    """The volume [x, y, z] with the block where the RAS position relative
    to the box centre has the signs of LAS in the outer 35% of each extent."""
    lin = ras_affine[:3, :3]
    centre = (np.array(DIMS) - 1) / 2.0
    half = np.abs(lin) @ centre
    v = np.zeros(DIMS, dtype=np.uint8)
    for idx in np.ndindex(*DIMS):
        p = lin @ (np.array(idx) - centre)
        if np.all(p * LAS > 0.3 * half):
            v[idx] = 200
    assert v.any()
    return v


def record(name, affine):
    cases.append({"file": name, "left_handed": bool(np.linalg.det(affine[:3, :3]) < 0),
                  "code": "".join(nib.aff2axcodes(affine))})


def nifti():
    for name, lin, qform_only in [
        ("ras", np.diag([1.0, 1.2, 1.5]), False),
        ("lps", np.diag([-1.0, -1.2, 1.5]), False),
        ("las_left_handed_qform", np.diag([-1.0, 1.2, 1.5]), True),
        ("air_sagittal", np.array([[0, 0, 1.5], [1.0, 0, 0], [0, -1.2, 0]]), False),
    ]:
        affine = np.eye(4)
        affine[:3, :3] = lin
        affine[:3, 3] = [-5.0, 7.0, 3.0]
        img = nib.Nifti1Image(marker(affine), affine)
        if qform_only:
            img.set_sform(None, code=0)
            img.set_qform(affine, code=1)
        else:
            img.set_qform(None, code=0)
            img.set_sform(affine, code=2)
        fname = f"nifti_{name}.nii"
        nib.save(img, os.path.join(OUT, fname))
        back = nib.load(os.path.join(OUT, fname))
        assert np.allclose(back.affine, affine, atol=1e-5), (name, back.affine)
        assert np.array_equal(np.asarray(back.dataobj), marker(affine))
        record(fname, back.affine)


def nrrd_files():
    for name, space, lin in [
        ("lps", "left-posterior-superior", np.diag([1.0, 1.2, 1.5])),
        ("ras_left_handed", "right-anterior-superior", np.diag([1.0, -1.2, 1.5])),
        ("lps_permuted", "left-posterior-superior", np.array([[0, 1.2, 0], [0, 0, -1.5], [1.0, 0, 0]])),
    ]:
        origin = np.array([2.0, -3.0, 4.0])
        affine = np.eye(4)
        affine[:3, :3] = lin
        affine[:3, 3] = origin
        ras = FLIP @ affine if space.startswith("left-posterior") else affine
        header = {"space": space, "space directions": lin.T, "space origin": origin, "encoding": "raw"}
        fname = f"nrrd_{name}.nrrd"
        nrrd.write(os.path.join(OUT, fname), marker(ras), header, index_order="F")
        data, h = nrrd.read(os.path.join(OUT, fname), index_order="F")
        assert np.array_equal(data, marker(ras))
        assert np.allclose(np.asarray(h["space directions"], dtype=float), lin.T)
        record(fname, ras)


def dicom():
    for name, step_sign in [("axial", 1.0), ("axial_left_handed", -1.0)]:
        folder = os.path.join(OUT, f"dicom_{name}")
        shutil.rmtree(folder, ignore_errors=True)
        os.makedirs(folder)
        row, col = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])  # LPS: i -> L, j -> P
        normal = np.cross(row, col)
        dc, dr, dz = 1.0, 1.2, 1.5
        first = np.array([-10.0, -20.0, 30.0])
        lps = np.eye(4)
        lps[:3, 0], lps[:3, 1], lps[:3, 2], lps[:3, 3] = row * dc, col * dr, normal * dz * step_sign, first
        ras = FLIP @ lps
        v = marker(ras)
        series = generate_uid(entropy_srcs=["ocray anatomy", name])
        for k in range(DIMS[2]):
            meta = FileMetaDataset()
            meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.4"
            meta.MediaStorageSOPInstanceUID = generate_uid(entropy_srcs=["ocray anatomy", name, str(k)])
            meta.TransferSyntaxUID = ExplicitVRLittleEndian
            ds = Dataset()
            ds.file_meta = meta
            ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID
            ds.Modality, ds.SeriesInstanceUID, ds.InstanceNumber = "MR", series, k + 1
            ds.ImageOrientationPatient = [*row, *col]
            ds.ImagePositionPatient = list(first + normal * dz * step_sign * k)
            ds.PixelSpacing = [dr, dc]
            ds.SliceThickness = dz
            ds.Rows, ds.Columns = DIMS[1], DIMS[0]
            ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
            ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 8, 8, 7, 0
            # Rows are y, columns x: the slice as [y, x].
            ds.PixelData = np.ascontiguousarray(v[:, :, k].T).tobytes()
            ds.save_as(os.path.join(folder, f"im{k + 1:02d}.dcm"), enforce_file_format=True)
        record(f"dicom_{name}", ras)


def main():
    os.makedirs(OUT, exist_ok=True)
    nifti()
    nrrd_files()
    dicom()
    with open(os.path.join(OUT, "cases.json"), "w") as f:
        json.dump({"marker": "LAS", "dims": DIMS, "cases": cases}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
