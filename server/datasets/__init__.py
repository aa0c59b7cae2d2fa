"""TAP-Vid datasets in and out of a project: the bridge between a project's storage (tracks in
the database, frames in the media store) and ``model.tapvid`` (the pickle formats, their
streaming writers and validating reader, the dataset statistics).

- ``export``: which videos and tracks a dataset holds, writing them in a format, zipping
  kinetics shards, and the retention of export files.
- ``imports``: staging and reading an uploaded dataset into ready videos and imported tracks.
- ``stats``: a project's dataset statistics and their histograms as a PNG.

The export and import jobs (``server.jobs.dataset_jobs``), the CLI (``server.cli.datasets``)
and the request side (``server.services.exports``, ``imports``, ``stats``) call these
modules; the rules in their docstrings are the documented behaviour of all of them. This
package re-exports nothing: import from the module.
"""
