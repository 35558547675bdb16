#!/usr/bin/env python3
"""The renderer's true error: a rendered frame against the path-traced reference.

Both frames are the tonemap node's aux radiance dumps (`r2m run ... --dump aux`,
aux/NNNN_radiance.pfm). Both are blurred by a Gaussian (sigma 1.5 px by default) first, so that
neither the reference's sampling noise nor edge aliasing counts as error; then, over the pixels
the reference sees lit, the relative luminance difference (Y - Y_ref) / Y_ref is summed up:
p50 / p99 / max of its magnitude, the shares of pixels more than 20 % too bright and too dark,
the same away from geometric edges (no depth or normal discontinuity within 3 px, from the
reference run's aux depth and normal), and the mean luminance of whole regions (image
rectangles given as name=x0,y0,x1,y1, in pixels, row 0 at the top).

Pure Python (no numpy): a 256x256 frame takes a few seconds.

  bench/reference_error.py out/gt/aux/0000_radiance.pfm out/pt/aux/0000_radiance.pfm \
      --aux out/pt/aux/0000 --region ceiling=80,0,176,40
"""
import argparse
import math
import struct
import sys


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        channels = {b"PF": 3, b"Pf": 1}[kind]
        width, height = map(int, f.readline().split())
        scale = float(f.readline())
        endian = "<" if scale < 0 else ">"
        count = width * height * channels
        data = struct.unpack(endian + "%df" % count, f.read(4 * count))
    # PFM stores the bottom row first; turn it so that row 0 is the top.
    rows = [data[(height - 1 - y) * width * channels:(height - y) * width * channels] for y in range(height)]
    flat = [v for row in rows for v in row]
    return width, height, channels, flat


def luminance(width, height, channels, data):
    if channels == 1:
        return list(data)
    return [0.2126 * data[3 * i] + 0.7152 * data[3 * i + 1] + 0.0722 * data[3 * i + 2] for i in range(width * height)]


def blur(width, height, values, sigma):
    if sigma <= 0:
        return list(values)
    radius = int(math.ceil(3 * sigma))
    kernel = [math.exp(-0.5 * (k / sigma) ** 2) for k in range(-radius, radius + 1)]

    def one_axis(src, w, h, horizontal):
        out = [0.0] * (w * h)
        for y in range(h):
            for x in range(w):
                total = weight = 0.0
                for k, g in enumerate(kernel):
                    d = k - radius
                    xx, yy = (x + d, y) if horizontal else (x, y + d)
                    # Clamped at the border: the weights renormalise over the pixels inside.
                    if 0 <= xx < w and 0 <= yy < h:
                        total += g * src[yy * w + xx]
                        weight += g
                out[y * w + x] = total / weight
        return out

    return one_axis(one_axis(values, width, height, True), width, height, False)


def percentile(sorted_values, q):
    if not sorted_values:
        return float("nan")
    index = min(len(sorted_values) - 1, max(0, int(math.ceil(q * len(sorted_values))) - 1))
    return sorted_values[index]


def edges(width, height, depth, normal, reach):
    """Pixels within `reach` of a depth jump (> 2 % relative) or normal crease (cos < 0.95)."""
    edge = [False] * (width * height)
    for y in range(height):
        for x in range(width):
            i = y * width + x
            for dx, dy in ((1, 0), (0, 1)):
                xx, yy = x + dx, y + dy
                if xx >= width or yy >= height:
                    continue
                j = yy * width + xx
                d0, d1 = depth[i], depth[j]
                jump = not (math.isfinite(d0) and math.isfinite(d1)) or abs(d0 - d1) > 0.02 * max(d0, d1, 1e-9)
                dot = sum(normal[3 * i + c] * normal[3 * j + c] for c in range(3))
                if jump or dot < 0.95:
                    edge[i] = edge[j] = True
    near = [False] * (width * height)
    for y in range(height):
        for x in range(width):
            if not edge[y * width + x]:
                continue
            for yy in range(max(0, y - reach), min(height, y + reach + 1)):
                for xx in range(max(0, x - reach), min(width, x + reach + 1)):
                    near[yy * width + xx] = True
    return near


def summarise(name, errors):
    magnitudes = sorted(abs(e) for e in errors)
    n = len(errors)
    bright = sum(1 for e in errors if e > 0.2) / max(n, 1)
    dark = sum(1 for e in errors if e < -0.2) / max(n, 1)
    print("%-8s pixels %6d  |rel| p50 %6.2f %%  p99 %6.2f %%  max %7.2f %%  >+20 %% %5.2f %%  <-20 %% %5.2f %%" %
          (name, n, 100 * percentile(magnitudes, 0.5), 100 * percentile(magnitudes, 0.99),
           100 * (magnitudes[-1] if magnitudes else float("nan")), 100 * bright, 100 * dark))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("image", help="the frame under test: aux radiance PFM")
    parser.add_argument("reference", help="the path-traced reference: aux radiance PFM")
    parser.add_argument("--sigma", type=float, default=1.5, help="Gaussian blur of both, pixels")
    parser.add_argument("--aux", help="prefix of the reference run's aux depth and normal (…/aux/0000)")
    parser.add_argument("--region", action="append", default=[], help="name=x0,y0,x1,y1 (pixels, exclusive end)")
    parser.add_argument("--min-luminance", type=float, default=1e-3,
                        help="pixels whose blurred reference luminance is below this share of the mean are left out")
    args = parser.parse_args()

    w, h, c, image = read_pfm(args.image)
    rw, rh, rc, reference = read_pfm(args.reference)
    if (w, h) != (rw, rh):
        sys.exit("the two images differ in size")
    y_image = blur(w, h, luminance(w, h, c, image), args.sigma)
    y_reference = blur(w, h, luminance(w, h, rc, reference), args.sigma)
    mean_reference = sum(y_reference) / len(y_reference)
    lit = [i for i in range(w * h) if y_reference[i] > args.min_luminance * mean_reference]
    errors = [(y_image[i] - y_reference[i]) / y_reference[i] for i in lit]
    print("%dx%d, blur sigma %.2f px, %d of %d pixels lit in the reference" % (w, h, args.sigma, len(lit), w * h))
    summarise("all", errors)
    if args.aux:
        _, _, _, depth = read_pfm(args.aux + "_depth.pfm")
        _, _, _, normal = read_pfm(args.aux + "_normal.pfm")
        near = edges(w, h, depth, normal, 3)
        summarise("smooth", [e for i, e in zip(lit, errors) if not near[i]])
    total_image = sum(y_image[i] for i in lit)
    total_reference = sum(y_reference[i] for i in lit)
    print("region   mean luminance: image / reference - 1")
    print("%-24s %+7.2f %%" % ("overall", 100 * (total_image / total_reference - 1)))
    for region in args.region:
        name, box = region.split("=")
        x0, y0, x1, y1 = map(int, box.split(","))
        pixels = [y * w + x for y in range(y0, y1) for x in range(x0, x1)]
        a = sum(y_image[i] for i in pixels)
        b = sum(y_reference[i] for i in pixels)
        print("%-24s %+7.2f %%  (%d px)" % (name, 100 * (a / b - 1) if b > 0 else float("nan"), len(pixels)))


if __name__ == "__main__":
    main()
