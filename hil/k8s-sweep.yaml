# The sweep of hil/slurm-sweep.sh as a Kubernetes Indexed Job: one pod per shard, pod i
# running `amb-hil sweep --shard $((JOB_COMPLETION_INDEX + 1))/4` (JOB_COMPLETION_INDEX is
# 0 … completions−1, set by Kubernetes), the outputs on a shared volume, then a merge Job.
#
#   kubectl apply -f hil/k8s-sweep.yaml -l amb-hil/part=shards
#   kubectl wait --for=condition=complete --timeout=1h job/amb-sweep
#   kubectl apply -f hil/k8s-sweep.yaml -l amb-hil/part=merge
#   kubectl wait --for=condition=complete --timeout=10m job/amb-sweep-merge
#   kubectl logs job/amb-sweep-merge
#
# The image is the repository's Containerfile (`podman build -t amb-hil:latest .`):
# `amb-hil` on PATH and the repository's hil/ and dbc/ in /opt/amb-hil (the working
# directory), run as an unprivileged user (uid 10001). The volume claim, mounted on /opt/amb-hil/sweeps,
# wants ReadWriteMany storage (NFS, CephFS, …) so that every pod writes to one folder; its
# storage class is the cluster's default. The sweep
# is the Slurm script's, shard for shard (tests/sweep_cluster.rs checks that, the shard
# arithmetic and the fields below): change the number of shards in `completions`,
# `parallelism`, both `/4` and the merge's list together. A shard that fails (a misspelled
# key: exit 2; a diverged variant: exit 1) fails the Job, and `sweep merge` refuses the
# incomplete set.
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: amb-sweeps
  labels:
    amb-hil/part: shards
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: amb-sweep
  labels:
    amb-hil/part: shards
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: amb-hil:latest
          workingDir: /opt/amb-hil
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec amb-hil sweep
              --rig hil/rsm.toml
              --scenario hil/scenarios/runup-0.1hz.toml
              --set inner_damping.log_decrement=0.0,0.05,0.1,0.2
              --set amplifier.dead_zone=0.05,0.1,0.2
              --jobs 2
              --shard $((JOB_COMPLETION_INDEX + 1))/4
              --out sweeps/damping/shard-$((JOB_COMPLETION_INDEX + 1))
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: sweeps
              mountPath: /opt/amb-hil/sweeps
      volumes:
        - name: sweeps
          persistentVolumeClaim:
            claimName: amb-sweeps
---
apiVersion: batch/v1
kind: Job
metadata:
  name: amb-sweep-merge
  labels:
    amb-hil/part: merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: amb-hil:latest
          workingDir: /opt/amb-hil
          command:
            - amb-hil
            - sweep
            - merge
            - sweeps/damping/shard-1
            - sweeps/damping/shard-2
            - sweeps/damping/shard-3
            - sweeps/damping/shard-4
            - --out
            - sweeps/damping/merged
          volumeMounts:
            - name: sweeps
              mountPath: /opt/amb-hil/sweeps
      volumes:
        - name: sweeps
          persistentVolumeClaim:
            claimName: amb-sweeps
