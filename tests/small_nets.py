"""The networks the tests build: small enough for tiny maps and a 2-core CI, one definition each."""

# Three levels (stride 4) with a receptive field smaller than the crop tests' maps, so crops are real crops.
STRIDE4_NET = dict(trunk_channels=[4, 6, 8], trunk_blocks=1, head_hidden=8)
# Two levels, for the tests that only need a working policy on a tiny map.
TWO_LEVEL_NET = dict(trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8)
# Three levels, wide enough that a few hundred steps fit a toy task.
THREE_LEVEL_NET = dict(trunk_channels=[8, 16, 16], trunk_blocks=1, head_hidden=16)
