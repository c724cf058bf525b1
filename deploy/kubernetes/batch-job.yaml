# A grapple campaign as a Kubernetes Indexed Job: 8 pods, pod I runs shard I/8 of the
# recordings under s3://BUCKET/campaign/ into s3://BUCKET/results (deploy/README.md).
# Then run merge-job.yaml. The image holds the grapple binary; the credentials come from
# the Secret `grapple-s3` (AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY, AWS_REGION and, for a
# non-AWS S3, AWS_ENDPOINT_URL).
apiVersion: batch/v1
kind: Job
metadata:
  name: grapple-campaign
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2      # a failed shard is re-run (a shard is idempotent)
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: REGISTRY/grapple:latest
          command: ["/bin/sh", "-c"]
          args:
            # The shard ran when it printed its summary line (exit 1 or 3 then means
            # failed or lossy recordings, rows of the status table); else the pod fails
            # and the index is retried.
            - >-
              line=$(grapple batch s3://BUCKET/campaign/ --out s3://BUCKET/results
              --shard "${JOB_COMPLETION_INDEX}/8" --jobs 2 --quiet); rc=$?;
              echo "$line"; case "$line" in batch:*) exit 0;; *) exit "$rc";; esac
          envFrom:
            - secretRef:
                name: grapple-s3
          resources:
            requests: { cpu: "2", memory: 1Gi }
            limits: { memory: 2Gi }
