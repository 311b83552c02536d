"""cad/step_occt: the compressed STEP FreeCAD opens (gzip of the STEP, reproducible) and OCCT's plain writer."""

from __future__ import annotations

import gzip

from lenticad.cad.step_occt import compress_step, write_step_plain


def test_stpz_is_the_gzipped_step_and_the_same_step_gives_the_same_bytes(tmp_path):
    text = b"ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n" * 50
    outs = []
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        step = tmp_path / sub / "part.step"
        step.write_bytes(text)
        target = compress_step(step)
        assert target.name == "part.stpZ" and not step.exists()
        assert gzip.decompress(target.read_bytes()) == text
        outs.append(target.read_bytes())
    assert outs[0] == outs[1]  # no name or time in the gzip header


def test_occts_plain_writer_writes_a_solid_that_reads_back(tmp_path):
    from build123d import Box, import_step

    box = Box(2.0, 3.0, 4.0)
    path = tmp_path / "box.step"
    write_step_plain(path, [box], pcurves=False)
    read = import_step(str(path)).solids()
    assert len(read) == 1 and abs(read[0].volume - 24.0) < 1e-9
