"""The studies: the paper's comparison, the ablation of direct code access, the noise sweep."""
