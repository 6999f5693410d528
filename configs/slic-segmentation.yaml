# The paper's segmenter: SLIC superpixels instead of Felzenszwalb's graph segmentation (the
# default since session 23; docs/perception.md "Ground labels by range", docs/navigation.md
# "Session 23").
#
# SLIC's compact superpixels (about 44 x 44 px at 40 regions on 320 x 240) take the far ground's
# few pixel rows together with what lies beside them. Noise-free answers, seed 0 outdoors: gravel
# read as lethal at 2-6 m 2.3-12.3 % of the time (Felzenszwalb 1.1-2.2 %), water read as passable at
# 2-5 m 5.3-20.3 % (1.6-7.8 %). Closed loop, ZeST outdoors: 44/100 against 60/100 with
# Felzenszwalb. It is about 10x faster (about 5 ms against 50 ms per 320 x 240 image); Table I of
# session 22 and earlier were measured with it.
#
#   zest bench nav --methods zest --config configs/slic-segmentation.yaml ...
segmentation:
  method: slic
