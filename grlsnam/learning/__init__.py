"""The learned meta-policy g_xi (paper Sec. 4.3, App. C): the set-encoder network and its
checkpoints. Training lives in the top-level ``training`` package."""
