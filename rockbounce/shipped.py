"""The campaigns behind the shipped model, relative to the repository (they are not installed
with the package: a source checkout has them under ``data/``)."""

# The shipped model's training runs: the training campaign and every one of its first 288 impacts
# run again with the membrane grid shifted (replicates).
SHIPPED_TRAINING = ("data/campaign_train.nc", "data/campaign_train_grid_1.nc")
# Three independent hypercubes (seeds 2, 3 and 4), scored by ``rockbounce validate``.
SHIPPED_HOLDOUTS = ("data/campaign_holdout.nc", "data/campaign_holdout_seed3.nc", "data/campaign_holdout_seed4.nc")
