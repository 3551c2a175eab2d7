# Zero to JupyterHub values for the course on a Kubernetes cluster (deploy/README.md).
# Written against the chart's published schema, jupyterhub/values.schema.yaml of chart 4.4.0
# (https://hub.jupyter.org/helm-chart/, JupyterHub 5.5.0 in the hub image). NOT run on a
# cluster by this project: there is none here. tests/test_deploy.py checks that it parses,
# uses only keys of that schema and carries the sizing figures of
# benchmarks/results/hub_sizing.json (benchmarks/bench_hub_sizing.py).
#   helm upgrade --install ilcourse jupyterhub --repo https://hub.jupyter.org/helm-chart/ \
#     --version 4.4.0 --namespace ilcourse --create-namespace --values deploy/values.yaml
hub:
  config:
    JupyterHub:
      admin_access: true
      # The university's login (deploy/README.md "Login"): GitHubOAuthenticator, GenericOAuthenticator
      # (Keycloak, Azure AD, Google) or LTI13Authenticator from the course's LMS.
      authenticator_class: generic-oauth
      # TAs and instructors (the roster's ta and instructor rows): the course-staff role below.
      load_groups:
        staff:
          users: []
    Authenticator:
      # The roster: only these names get in (python hub/hub.py roster-values --roster
      # hub/roster.csv prints this block, as JSON, from the roster CSV). allow_all stays false.
      allow_all: false
      allowed_users: []
      admin_users: []
    GenericOAuthenticator:
      client_id: "ASK-YOUR-IDENTITY-PROVIDER"
      client_secret: "ASK-YOUR-IDENTITY-PROVIDER"
      oauth_callback_url: "https://HUB.EXAMPLE.EDU/hub/oauth_callback"
      authorize_url: "https://LOGIN.EXAMPLE.EDU/authorize"
      token_url: "https://LOGIN.EXAMPLE.EDU/token"
      userdata_url: "https://LOGIN.EXAMPLE.EDU/userinfo"
      username_claim: preferred_username
  loadRoles:
    course-staff:
      description: TAs and instructors open, start and stop students' servers
      scopes: ["access:servers", "admin:servers", "list:users", "read:users"]
      groups: ["staff"]
  concurrentSpawnLimit: 64

singleuser:
  # Built by repo2docker from the student tree (requirements.txt, runtime.txt and postBuild of
  # deploy/image/, generated from the locks): repo2docker --push --image-name REGISTRY/ilcourse-student:TAG DIR
  image:
    name: REGISTRY.EXAMPLE.EDU/ilcourse-student
    tag: "2026.12"
  defaultUrl: /lab
  # Figures from benchmarks/results/hub_sizing.json (every notebook measured): the guarantee is the
  # largest peak of one student's server and kernel, rounded up; the limit leaves room for a second
  # kernel. CPU: one thread per kernel; the guarantee follows the students per core of the JSON.
  # (G here is GiB: KubeSpawner's byte suffixes are powers of 1024.)
  memory:
    guarantee: 1G
    limit: 2G
  cpu:
    guarantee: 1.0
    limit: 1
  extraEnv:
    OMP_NUM_THREADS: "1"
    MKL_NUM_THREADS: "1"
    OPENBLAS_NUM_THREADS: "1"
    MPLBACKEND: Agg
  # nbgitpuller at every start: the student tree merges into the home, students' edits kept.
  lifecycleHooks:
    postStart:
      exec:
        command:
          - gitpuller
          - https://github.com/ilcourse/ilcourse-student
          - main
          - course
  storage:
    capacity: 2Gi
  startTimeout: 300

cull:
  enabled: true
  timeout: 3600
  every: 300

prePuller:
  hook:
    enabled: true
  continuous:
    enabled: true

scheduling:
  userScheduler:
    enabled: true
  podPriority:
    enabled: true
  userPlaceholder:
    enabled: true
    replicas: 4
