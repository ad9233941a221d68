"""Rebuild perlin_reference.npz: Ken Perlin's reference ImprovedNoise.java (this folder) at 4,096 points.

Run from the repository root with any Python that has numpy, and a JDK (javac, java) on the PATH:

    python tests/engine/data/make_perlin_reference.py

The points (float64, shape (4096, 3)) and the reference's results (float64, shape (4096,)) are stored bit for bit
(the Java program reads and writes the IEEE 754 bits in hex). Built with OpenJDK 17 and numpy 2.x; the points
come from np.random.default_rng(2002) here and are stored, so the test does not depend on numpy's streams.
"""

import pathlib
import subprocess
import tempfile

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent


def points() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(2002)
    lattice = rng.integers(-600, 600, (256, 3)).astype(np.float64)
    near = rng.integers(-600, 600, (1024, 3)).astype(np.float64)
    step = rng.integers(-1, 2, (1024, 3))  # -1, 0, +1 ulp per coordinate
    near = np.where(step < 0, np.nextafter(near, -np.inf), np.where(step > 0, np.nextafter(near, np.inf), near))
    big = rng.uniform(-1.0, 1.0, (512, 3)) * 10.0 ** rng.uniform(3, 9.3, (512, 1))  # up to +-2e9 (Java's int)
    big[:64] = np.round(big[:64]) + rng.choice([0.5, 0.25, 1e-3, 0.999], (64, 3))
    big[64:96] = np.sign(big[64:96]) * 1e6 + rng.uniform(-2, 2, (32, 3))
    return {
        "random": rng.uniform(-300.0, 300.0, (2048, 3)),  # beyond the period of 256, both signs
        "lattice": lattice,
        "lattice_ulp": near,
        "large": big,
        "small": np.concatenate([rng.normal(0.0, 1e-3, (224, 3)), np.array([[0.0, 0.0, 0.0], [-0.0, 0.0, -0.0]]),
                                 rng.choice([0.5, -0.5, 1e-300, -1e-300, 5e-324], (30, 3))]),
    }


def main() -> None:
    groups = points()
    pts = np.concatenate(list(groups.values()))
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["javac", "-d", tmp, str(HERE / "ImprovedNoise.java")], check=True)
        lines = "\n".join(" ".join(f"{int(b):016x}" for b in row) for row in pts.view(np.uint64)) + "\n"
        run = subprocess.run(["java", "-cp", tmp, "ImprovedNoise"], input=lines, capture_output=True, text=True,
                             check=True)
    values = np.array([int(h, 16) for h in run.stdout.split()], dtype=np.uint64).view(np.float64)
    assert values.shape == (pts.shape[0],)
    names = np.concatenate([[name] * len(g) for name, g in groups.items()])
    np.savez_compressed(HERE / "perlin_reference.npz", points=pts, values=values, group=names)
    print(f"{pts.shape[0]} points written to {HERE / 'perlin_reference.npz'}")


if __name__ == "__main__":
    main()
