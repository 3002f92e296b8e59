"""The context translation model (stages train-ctrl and translate, §3.4.2-3.4.3, §3.6.1-3.6.2):
the network of Table 3.1 trained on L_trans + L_rec + L_align (`model`), and the
demonstrations translated into each target scene with Table 3.3's success (`translate`).
"""
