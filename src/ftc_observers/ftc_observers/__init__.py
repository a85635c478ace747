"""NN uncertainty observer, super-twisting velocity/fault observer and fault diagnosis (Van &
Kang, ICIC 2013).
"""
