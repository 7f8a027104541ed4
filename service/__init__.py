"""rotorphase service: the CLI, the REST API, the job queue and its workers."""
